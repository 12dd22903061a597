# bevy_mocap sensor firmware: builds every sketch for the Arduino Pro Mini (ATmega328P,
# 16 MHz) with Debian's avr-gcc and Arduino core, prints flash/RAM use, and runs the host
# unit tests of the portable code against tests/vectors/wire.txt.
#
#   make                 every firmware image + size report + host tests
#   make host-test       host tests only (needs just a C compiler)
#   make sim             the simavr harness (build/sim/mocap_sim) and the images it runs
#   make flash IMAGE=mocap_sensor PORT=/dev/ttyUSB0   upload with avrdude (docs/HARDWARE.md)
#
# A plain avr-gcc Makefile rather than arduino-mk: Debian's arduino-mk depends on the whole
# Java Arduino IDE (about 50 packages) for what are a dozen compile rules here, and this way
# the flags, the sketch list and the size check are in one readable place.
#
# Debian packages: gcc-avr avr-libc arduino-core-avr (firmware); simavr libsimavr-dev
# libelf-dev (simulation); avrdude (flashing).

# No built-in rules or suffix rules: every file this Makefile makes is under build/, by the
# rules below. With make's built-in rules, `make -B` once "remade" the Arduino core's
# installed header `new` from `new.cpp` with the host compiler (the header was listed in a
# dependency file), failed and deleted it.
MAKEFLAGS += --no-builtin-rules --no-builtin-variables
.SUFFIXES:

ARDUINO_AVR ?= /usr/share/arduino/hardware/arduino/avr
MCU := atmega328p
F_CPU := 16000000L
# The Pro Mini's bootloader keeps 2 KB of the 32 KB flash.
FLASH_LIMIT := 30720
RAM_LIMIT := 2048
# Static RAM (.data + .bss) must leave this much for the stack.
STACK_RESERVE := 512
BUILD := build
VECTORS := ../tests/vectors/wire.txt
# Extra -D settings for the sensor images (see sketches/mocap_sensor/config.h).
SENSOR_DEFINES ?=

AVR_CC := avr-gcc
AVR_CXX := avr-g++
AVR_AR := avr-gcc-ar
AVR_OBJCOPY := avr-objcopy
AVR_SIZE := avr-size
HOST_CC ?= cc
# `make V=1` shows the full commands.
V ?= 0
ifeq ($(V),0)
Q := @
say = @echo "  $(1) $(2)"
else
Q :=
say = @true
endif

CORE_DIR := $(ARDUINO_AVR)/cores/arduino
VARIANT_DIR := $(ARDUINO_AVR)/variants/eightanaloginputs
LIB_DIR := $(ARDUINO_AVR)/libraries
ARDUINO_INCLUDES := -I$(CORE_DIR) -I$(VARIANT_DIR) -I$(LIB_DIR)/SoftwareSerial/src \
	-I$(LIB_DIR)/EEPROM/src
# Run after every compile: drops from the new dependency file (-MMD -MP) every path outside
# firmware/ (they are all absolute: the Arduino core, avr-libc), so that no installed file
# ever becomes a prerequisite or a target here. (`-isystem` would leave them out too, but
# avr-g++ then wraps those headers in extern "C" and the core no longer compiles.)
fix_deps = $(Q)sed -i -E -e 's@(^|[[:space:]])/[^[:space:]]+@@g' -e '/^[[:space:]]*:/d' $(1)

# DECIMAL_DIG: Debian's avr-gcc 5.4 lacks it, the Arduino core's WString.cpp needs it.
AVR_COMMON := -mmcu=$(MCU) -DF_CPU=$(F_CPU) -DARDUINO=10819 -DARDUINO_AVR_PRO \
	-DARDUINO_ARCH_AVR -DDECIMAL_DIG=9 -Os -g -flto -ffunction-sections -fdata-sections -MMD -MP
AVR_CFLAGS := $(AVR_COMMON) -std=gnu11
AVR_CXXFLAGS := $(AVR_COMMON) -std=gnu++11 -fpermissive -fno-exceptions -fno-threadsafe-statics
# Our own code is warning-clean; the Arduino core and libraries are compiled as the IDE does.
OWN_WARNINGS := -Wall -Wextra -Werror
VENDOR_WARNINGS := -w
AVR_LDFLAGS := -mmcu=$(MCU) -Os -flto -fuse-linker-plugin -Wl,--gc-sections

PORTABLE_SRC := $(wildcard lib/*.c)
PORTABLE_HDR := $(wildcard lib/*.h)

# Arduino core and the libraries the sketches use.
CORE_SRC := $(wildcard $(CORE_DIR)/*.c) $(wildcard $(CORE_DIR)/*.cpp) $(wildcard $(CORE_DIR)/*.S)
# No Wire: avr/twi_master.c polls the bus instead (see there why).
LIBS_SRC := $(LIB_DIR)/SoftwareSerial/src/SoftwareSerial.cpp
vendor_obj = $(BUILD)/avr/vendor/$(notdir $(1)).o
CORE_OBJ := $(foreach s,$(CORE_SRC) $(LIBS_SRC),$(call vendor_obj,$(s)))
CORE_LIB := $(BUILD)/avr/libarduino.a

# Firmware images: name, sketch, extra defines.
IMAGES := mocap_sensor mocap_sensor_quat mocap_sensor_text mocap_calibrate print_check
sketch_of_mocap_sensor := mocap_sensor
defines_of_mocap_sensor := $(SENSOR_DEFINES)
sketch_of_mocap_sensor_quat := mocap_sensor
defines_of_mocap_sensor_quat := -DMOCAP_MODE=MOCAP_MODE_QUAT $(SENSOR_DEFINES)
sketch_of_mocap_sensor_text := mocap_sensor
defines_of_mocap_sensor_text := -DMOCAP_MODE=MOCAP_MODE_TEXT $(SENSOR_DEFINES)
sketch_of_mocap_calibrate := mocap_calibrate
defines_of_mocap_calibrate :=
# A test image, run in the simulator: our float printing against Arduino's.
sketch_of_print_check := print_check
defines_of_print_check :=

ELFS := $(foreach i,$(IMAGES),$(BUILD)/$(i).elf)
HEXES := $(ELFS:.elf=.hex)

.PHONY: all firmware sizes host-test sim flash clean check-avr-tools
.DEFAULT_GOAL := all

all: firmware host-test

firmware: sizes

check-avr-tools:
	@command -v $(AVR_CXX) >/dev/null || { echo "firmware: $(AVR_CXX) not found (apt-get install gcc-avr avr-libc arduino-core-avr)" >&2; exit 1; }
	@test -f $(CORE_DIR)/Arduino.h || { echo "firmware: no Arduino core at $(CORE_DIR) (apt-get install arduino-core-avr)" >&2; exit 1; }

# --- Arduino core -----------------------------------------------------------------------
define vendor_rule
$(call vendor_obj,$(1)): $(1) | check-avr-tools
	@mkdir -p $$(dir $$@)
	$$(call say,CC,$$(notdir $$<))
	$(Q)$(if $(filter %.c,$(1)),$(AVR_CC) $(AVR_CFLAGS),$(if $(filter %.S,$(1)),$(AVR_CC) $(AVR_CFLAGS) -x assembler-with-cpp,$(AVR_CXX) $(AVR_CXXFLAGS))) $(VENDOR_WARNINGS) $(ARDUINO_INCLUDES) -c $$< -o $$@
	$$(call fix_deps,$$(@:.o=.d))
endef
$(foreach s,$(CORE_SRC) $(LIBS_SRC),$(eval $(call vendor_rule,$(s))))

$(CORE_LIB): $(CORE_OBJ)
	@rm -f $@
	$(call say,AR,$@)
	$(Q)$(AVR_AR) rcs $@ $^

# --- Firmware images --------------------------------------------------------------------
# Each image compiles the portable code, the AVR drivers and its sketch with its defines.
# A stamp holding the image's defines, rewritten when they change, so that a new
# SENSOR_DEFINES rebuilds the sketch.
define image_rule
$(1)_STAMP := $(BUILD)/avr/$(1)/defines.txt
ifneq ($$(strip $$(file <$$($(1)_STAMP))),$$(strip $(defines_of_$(1)) .))
$$(shell mkdir -p $(BUILD)/avr/$(1))
$$(file >$$($(1)_STAMP),$(defines_of_$(1)) .)
endif
$(1)_OBJ := $(patsubst lib/%.c,$(BUILD)/avr/$(1)/lib/%.o,$(PORTABLE_SRC)) \
	$(patsubst avr/%.cpp,$(BUILD)/avr/$(1)/avr/%.o,$(wildcard avr/*.cpp)) \
	$(patsubst avr/%.c,$(BUILD)/avr/$(1)/avr/%.o,$(wildcard avr/*.c)) \
	$(BUILD)/avr/$(1)/$(sketch_of_$(1)).o
$(BUILD)/avr/$(1)/lib/%.o: lib/%.c | check-avr-tools
	@mkdir -p $$(dir $$@)
	$$(call say,CC,$$< [$(1)])
	$(Q)$(AVR_CC) $(AVR_CFLAGS) $(OWN_WARNINGS) -Ilib -c $$< -o $$@
	$$(call fix_deps,$$(@:.o=.d))
$(BUILD)/avr/$(1)/avr/%.o: avr/%.c | check-avr-tools
	@mkdir -p $$(dir $$@)
	$$(call say,CC,$$< [$(1)])
	$(Q)$(AVR_CC) $(AVR_CFLAGS) $(OWN_WARNINGS) -Iavr -c $$< -o $$@
	$$(call fix_deps,$$(@:.o=.d))
$(BUILD)/avr/$(1)/avr/%.o: avr/%.cpp | check-avr-tools
	@mkdir -p $$(dir $$@)
	$$(call say,CXX,$$< [$(1)])
	$(Q)$(AVR_CXX) $(AVR_CXXFLAGS) $(OWN_WARNINGS) $(ARDUINO_INCLUDES) -Ilib -Iavr -c $$< -o $$@
	$$(call fix_deps,$$(@:.o=.d))
$(BUILD)/avr/$(1)/$(sketch_of_$(1)).o: sketches/$(sketch_of_$(1))/$(sketch_of_$(1)).ino $(wildcard sketches/$(sketch_of_$(1))/*.h) $$($(1)_STAMP) Makefile | check-avr-tools
	@mkdir -p $$(dir $$@)
	$$(call say,CXX,$$< [$(1)])
	$(Q)$(AVR_CXX) $(AVR_CXXFLAGS) $(OWN_WARNINGS) $(defines_of_$(1)) $(ARDUINO_INCLUDES) -Ilib -Iavr -Isketches/$(sketch_of_$(1)) -x c++ -include Arduino.h -c $$< -o $$@
	$$(call fix_deps,$$(@:.o=.d))
$(BUILD)/$(1).elf: $$($(1)_OBJ) $(CORE_LIB)
	$$(call say,LD,$$@)
	$(Q)$(AVR_CC) $(AVR_LDFLAGS) -o $$@ $$($(1)_OBJ) $(CORE_LIB) -lm
endef
$(foreach i,$(IMAGES),$(eval $(call image_rule,$(i))))

%.hex: %.elf
	$(Q)$(AVR_OBJCOPY) -O ihex -R .eeprom $< $@

# Flash = .text + .data (the initialised data is stored in flash); static RAM = .data + .bss.
sizes: $(HEXES)
	@echo "firmware: flash and RAM use (ATmega328P: $(FLASH_LIMIT) B flash after the bootloader, $(RAM_LIMIT) B RAM)"
	@fail=0; for elf in $(ELFS); do \
		set -- $$($(AVR_SIZE) -A $$elf | awk '$$1==".text"{t=$$2} $$1==".data"{d=$$2} $$1==".bss"{b=$$2} $$1==".noinit"{n=$$2} END{print t+d, d+b+n}'); \
		flash=$$1; ram=$$2; \
		printf '  %-20s flash %6d B (%2d%%)   RAM %5d B (%2d%%) static, %4d B left for the stack\n' \
			$$(basename $$elf .elf) $$flash $$((flash * 100 / $(FLASH_LIMIT))) $$ram $$((ram * 100 / $(RAM_LIMIT))) $$(($(RAM_LIMIT) - ram)); \
		if [ $$flash -gt $(FLASH_LIMIT) ]; then echo "firmware: $$elf does not fit the flash" >&2; fail=1; fi; \
		if [ $$ram -gt $$(($(RAM_LIMIT) - $(STACK_RESERVE))) ]; then echo "firmware: $$elf leaves less than $(STACK_RESERVE) B of RAM for the stack" >&2; fail=1; fi; \
	done; exit $$fail

# --- Host tests -------------------------------------------------------------------------
HOST_CFLAGS := -std=c11 -O1 -g -Wall -Wextra -Wconversion -Werror -Ilib -Itest
$(BUILD)/host/host_tests: $(PORTABLE_SRC) $(PORTABLE_HDR) $(wildcard test/*.c test/*.h) Makefile
	@mkdir -p $(dir $@)
	$(call say,CC,$@)
	$(Q)$(HOST_CC) $(HOST_CFLAGS) $(PORTABLE_SRC) $(wildcard test/*.c) -lm -o $@

host-test: $(BUILD)/host/host_tests
	$(BUILD)/host/host_tests $(VECTORS)

# --- Simulation -------------------------------------------------------------------------
SIM_CFLAGS := -std=gnu11 -O2 -g -Wall -Wextra -Werror $(shell pkg-config --cflags simavr 2>/dev/null || echo -I/usr/include/simavr)
SIM_LIBS := $(shell pkg-config --libs simavr 2>/dev/null || echo -lsimavr) -lelf -lm -lutil
$(BUILD)/sim/mocap_sim: $(wildcard sim/*.c sim/*.h) Makefile
	@test -f /usr/include/simavr/sim_avr.h || { echo "firmware: simavr headers not found (apt-get install simavr libsimavr-dev libelf-dev)" >&2; exit 1; }
	@mkdir -p $(dir $@)
	$(call say,CC,$@)
	$(Q)$(HOST_CC) $(SIM_CFLAGS) $(wildcard sim/*.c) $(SIM_LIBS) -o $@

sim: $(BUILD)/sim/mocap_sim $(ELFS)

# --- Flashing ---------------------------------------------------------------------------
IMAGE ?= mocap_sensor
PORT ?= /dev/ttyUSB0
flash: $(BUILD)/$(IMAGE).hex
	avrdude -p $(MCU) -c arduino -P $(PORT) -b 57600 -D -U flash:w:$<:i

clean:
	rm -rf $(BUILD)

# Dependency files (-MMD). One left by an older Makefile may still name the Arduino core's
# headers; without built-in rules make has no way to "remake" them, so they are only read.
-include $(shell find $(BUILD) -name '*.d' 2>/dev/null)
