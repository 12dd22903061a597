# Source this before cargo (CI does): one shared target directory outside the clone, and the
# fast clang + mold linker when both are installed (`apt-get install clang mold`).
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$HOME/.cache/bevy_mocap-target}"
if [ -z "${RUSTFLAGS:-}" ] && command -v clang >/dev/null 2>&1 && command -v mold >/dev/null 2>&1; then
    export CARGO_TARGET_X86_64_UNKNOWN_LINUX_GNU_LINKER=clang
    export RUSTFLAGS="-C link-arg=-fuse-ld=mold"
fi
