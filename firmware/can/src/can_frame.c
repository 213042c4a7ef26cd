/* mrobs — CAN FD length <-> DLC code (ISO 11898-1:2015). */
#include "mrobs/can_frame.h"

static const uint8_t k_dlc_len[16] = {0u, 1u, 2u, 3u, 4u, 5u, 6u, 7u, 8u, 12u, 16u, 20u, 24u, 32u, 48u, 64u};

uint8_t mrobs_can_dlc_to_len(uint8_t dlc)
{
    return k_dlc_len[dlc & 0x0Fu];
}

uint8_t mrobs_can_len_to_dlc(uint8_t len)
{
    for (uint8_t dlc = 0u; dlc < 16u; ++dlc) {
        if (k_dlc_len[dlc] >= len) {
            return dlc;
        }
    }
    return 15u;
}
