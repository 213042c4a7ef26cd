/* mrobs — E2E configuration per DBC message (constants generated from the DBC). */
#include "mrobs/can_msgs.h"

#include <stddef.h>

#define MS_TO_US(ms) ((uint32_t)(ms)*1000u)

const mrobs_e2e_config_t mrobs_can_e2e_accel_sprung = {
    MROBS_CAN_ACCEL_SPRUNG_E2E_DATA_ID, MROBS_CAN_ACCEL_SPRUNG_LENGTH,
    MROBS_CAN_ACCEL_SPRUNG_E2E_MAX_DELTA_COUNTER, MS_TO_US(MROBS_CAN_ACCEL_SPRUNG_RX_TIMEOUT_MS)};
const mrobs_e2e_config_t mrobs_can_e2e_accel_unsprung = {
    MROBS_CAN_ACCEL_UNSPRUNG_E2E_DATA_ID, MROBS_CAN_ACCEL_UNSPRUNG_LENGTH,
    MROBS_CAN_ACCEL_UNSPRUNG_E2E_MAX_DELTA_COUNTER, MS_TO_US(MROBS_CAN_ACCEL_UNSPRUNG_RX_TIMEOUT_MS)};
const mrobs_e2e_config_t mrobs_can_e2e_damper_current_cmd = {
    MROBS_CAN_DAMPER_CURRENT_CMD_E2E_DATA_ID, MROBS_CAN_DAMPER_CURRENT_CMD_LENGTH,
    MROBS_CAN_DAMPER_CURRENT_CMD_E2E_MAX_DELTA_COUNTER, MS_TO_US(MROBS_CAN_DAMPER_CURRENT_CMD_RX_TIMEOUT_MS)};
const mrobs_e2e_config_t mrobs_can_e2e_observer_output = {
    MROBS_CAN_OBSERVER_OUTPUT_E2E_DATA_ID, MROBS_CAN_OBSERVER_OUTPUT_LENGTH,
    MROBS_CAN_OBSERVER_OUTPUT_E2E_MAX_DELTA_COUNTER, MS_TO_US(MROBS_CAN_OBSERVER_OUTPUT_RX_TIMEOUT_MS)};
const mrobs_e2e_config_t mrobs_can_e2e_observer_diag = {
    MROBS_CAN_OBSERVER_DIAG_E2E_DATA_ID, MROBS_CAN_OBSERVER_DIAG_LENGTH,
    MROBS_CAN_OBSERVER_DIAG_E2E_MAX_DELTA_COUNTER, MS_TO_US(MROBS_CAN_OBSERVER_DIAG_RX_TIMEOUT_MS)};

const mrobs_e2e_config_t *mrobs_can_e2e_config_for_id(uint32_t id)
{
    switch (id) {
    case MROBS_CAN_ACCEL_SPRUNG_FRAME_ID:
        return &mrobs_can_e2e_accel_sprung;
    case MROBS_CAN_ACCEL_UNSPRUNG_FRAME_ID:
        return &mrobs_can_e2e_accel_unsprung;
    case MROBS_CAN_DAMPER_CURRENT_CMD_FRAME_ID:
        return &mrobs_can_e2e_damper_current_cmd;
    case MROBS_CAN_OBSERVER_OUTPUT_FRAME_ID:
        return &mrobs_can_e2e_observer_output;
    case MROBS_CAN_OBSERVER_DIAG_FRAME_ID:
        return &mrobs_can_e2e_observer_diag;
    default:
        return NULL;
    }
}
