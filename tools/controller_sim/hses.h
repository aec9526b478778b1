/**
 * hses.h - Yaskawa High Speed Ethernet Server (HSES, UDP 10040) packets, byte-exact per
 * docs/yaskawa.md "HSES: the High Speed Ethernet Server" (sources named there: hsinkoyu/fs100
 * fs100.py, fizyr/yaskawa_ethernet, Yaskawa-Global/HSES_Dissector, moto-hses docs). All fields
 * little-endian, even on the FS100. The codec is pure C99; hses_handle executes a request
 * against the host build's in-memory controller (motoplus/host).
 */
#ifndef BINPICK_HSES_H
#define BINPICK_HSES_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define HSES_HEADER_SIZE 32
#define HSES_MAX_DATA 479
#define HSES_MAX_PACKET (HSES_HEADER_SIZE + HSES_MAX_DATA)
#define HSES_POS_BLOCK_SIZE 52
#define HSES_ALARM_BLOCK_SIZE 60

#define HSES_DIVISION_ROBOT 1
#define HSES_DIVISION_FILE 2
#define HSES_BLOCK_ANSWER 0x80000000u

/** Commands (docs/yaskawa.md "Commands"). */
#define HSES_CMD_ALARM 0x70
#define HSES_CMD_STATUS 0x72
#define HSES_CMD_IO 0x78
#define HSES_CMD_BVAR 0x7A
#define HSES_CMD_PVAR 0x7F

/** Services (docs/yaskawa.md "Services"). */
#define HSES_SVC_GET_ALL 0x01
#define HSES_SVC_SET_ALL 0x02
#define HSES_SVC_GET_SINGLE 0x0E
#define HSES_SVC_SET_SINGLE 0x10

/** Answer status: 0 OK, 0x1F error with an added status (docs/yaskawa.md "Status codes"). */
#define HSES_STATUS_OK 0x00
#define HSES_STATUS_ERROR 0x1F
/** Added status codes named in docs/yaskawa.md. */
#define HSES_ADD_SERVO_OFF 0x2070
#define HSES_ADD_UNDEFINED_PVAR 0xB001
/**
 * Added status codes the simulator chose for cases the public sources do not cover
 * (docs/yaskawa.md "Status codes"); a PC must treat any non-zero status as an error and only
 * log the added status.
 */
#define HSES_ADD_BAD_COMMAND 0x0008
#define HSES_ADD_BAD_SERVICE 0x0009
#define HSES_ADD_BAD_INSTANCE 0x0028
#define HSES_ADD_BAD_DATA 0x0014
#define HSES_ADD_READ_ONLY 0x0029

/** Position block types (docs/yaskawa.md: 0 pulse, 16 base, 17 robot, 18 user, 19 tool). */
#define HSES_POS_PULSE 0
#define HSES_POS_BASE 16
#define HSES_POS_ROBOT 17
#define HSES_POS_USER 18
#define HSES_POS_TOOL 19

/** Decode errors. */
#define HSES_E_SHORT (-1)
#define HSES_E_MAGIC (-2)
#define HSES_E_HEADER_SIZE (-3)
#define HSES_E_DATA_SIZE (-4)

typedef struct {
    uint16_t data_size;
    uint8_t division;
    uint8_t ack;
    uint8_t req_id;
    uint32_t block;
    uint16_t command;
    uint16_t instance;
    uint8_t attribute;
    uint8_t service;
    const uint8_t *data; /**< points into the decoded buffer */
} hses_request;

typedef struct {
    uint16_t data_size;
    uint8_t division;
    uint8_t ack;
    uint8_t req_id;
    uint32_t block;
    uint8_t service; /**< request service + 0x80 */
    uint8_t status;
    uint8_t added_size; /**< in 16-bit words */
    uint16_t added_status;
    const uint8_t *data;
} hses_answer;

/** 52-byte position block: 5 x u32 then 8 x i32 (X Y Z um, Rx Ry Rz 0.0001 deg, 2 more). */
typedef struct {
    uint32_t type;
    uint32_t figure;
    uint32_t tool;
    uint32_t user;
    uint32_t ext_figure;
    int32_t axis[8];
} hses_position;

int hses_decode_request(const uint8_t *buf, size_t len, hses_request *out);
int hses_decode_answer(const uint8_t *buf, size_t len, hses_answer *out);

/** Returns the packet length, or 0 when it does not fit cap or n > HSES_MAX_DATA. */
size_t hses_encode_request(uint8_t *out, size_t cap, uint8_t division, uint8_t req_id,
                           uint16_t command, uint16_t instance, uint8_t attribute,
                           uint8_t service, const uint8_t *data, uint16_t n);
size_t hses_encode_answer(uint8_t *out, size_t cap, const hses_request *req, uint8_t status,
                          uint16_t added_status, const uint8_t *data, uint16_t n);

void hses_encode_position(uint8_t out[HSES_POS_BLOCK_SIZE], const hses_position *p);
void hses_decode_position(const uint8_t in[HSES_POS_BLOCK_SIZE], hses_position *p);

/**
 * Execute one request datagram against the host controller state (commands 0x70 alarm,
 * 0x72 status, 0x78 I/O, 0x7A B variable, 0x7F P variable) and write the answer. Returns the
 * answer length, or 0 when the datagram is not an HSES request (no answer is sent).
 */
size_t hses_handle(const uint8_t *req, size_t len, uint8_t *ans, size_t cap);

#ifdef __cplusplus
}
#endif

#endif
