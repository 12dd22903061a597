#include "mocap_crc16.h"

#ifdef __AVR__
#include <util/crc16.h>
#endif

uint16_t mocap_crc16_update(uint16_t crc, uint8_t byte)
{
#ifdef __AVR__
    return _crc_xmodem_update(crc, byte);
#else
    crc ^= (uint16_t)byte << 8;
    for (uint8_t bit = 0; bit < 8; bit++) {
        crc = (crc & 0x8000u) ? (uint16_t)((crc << 1) ^ 0x1021u) : (uint16_t)(crc << 1);
    }
    return crc;
#endif
}

uint16_t mocap_crc16(const uint8_t *data, uint8_t len)
{
    uint16_t crc = MOCAP_CRC16_INIT;
    for (uint8_t i = 0; i < len; i++) {
        crc = mocap_crc16_update(crc, data[i]);
    }
    return crc;
}
