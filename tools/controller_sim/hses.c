/**
 * hses.c - see hses.h. Offsets are those of docs/yaskawa.md "Request header" and "Answer
 * header".
 */
#include "hses.h"

#include <string.h>
#include <stdio.h>

#include "bp_config.h"
#include "mp_host.h"

static void put16(uint8_t *p, uint16_t v)
{
    p[0] = (uint8_t)(v & 0xFF);
    p[1] = (uint8_t)(v >> 8);
}

static void put32(uint8_t *p, uint32_t v)
{
    p[0] = (uint8_t)(v & 0xFF);
    p[1] = (uint8_t)((v >> 8) & 0xFF);
    p[2] = (uint8_t)((v >> 16) & 0xFF);
    p[3] = (uint8_t)(v >> 24);
}

static uint16_t get16(const uint8_t *p) { return (uint16_t)(p[0] | (p[1] << 8)); }

static uint32_t get32(const uint8_t *p)
{
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) |
           ((uint32_t)p[3] << 24);
}

/** Bytes 0..23, common to request and answer: "YERC", u16 0x20, u16 data size, u8 3,
 *  u8 division, u8 ack, u8 request id, u32 block number, "99999999". */
static void put_common(uint8_t *out, uint16_t data_size, uint8_t division, uint8_t ack,
                       uint8_t req_id, uint32_t block)
{
    memcpy(out, "YERC", 4);
    put16(out + 4, HSES_HEADER_SIZE);
    put16(out + 6, data_size);
    out[8] = 3;
    out[9] = division;
    out[10] = ack;
    out[11] = req_id;
    put32(out + 12, block);
    memcpy(out + 16, "99999999", 8);
}

static int check_common(const uint8_t *buf, size_t len, uint16_t *data_size)
{
    if (buf == NULL || len < HSES_HEADER_SIZE)
        return HSES_E_SHORT;
    if (memcmp(buf, "YERC", 4) != 0)
        return HSES_E_MAGIC;
    if (get16(buf + 4) != HSES_HEADER_SIZE)
        return HSES_E_HEADER_SIZE;
    *data_size = get16(buf + 6);
    if (*data_size > HSES_MAX_DATA || (size_t)HSES_HEADER_SIZE + *data_size != len)
        return HSES_E_DATA_SIZE;
    return 0;
}

int hses_decode_request(const uint8_t *buf, size_t len, hses_request *out)
{
    uint16_t n = 0;
    int rc = check_common(buf, len, &n);
    if (rc != 0)
        return rc;
    out->data_size = n;
    out->division = buf[9];
    out->ack = buf[10];
    out->req_id = buf[11];
    out->block = get32(buf + 12);
    out->command = get16(buf + 24);
    out->instance = get16(buf + 26);
    out->attribute = buf[28];
    out->service = buf[29];
    out->data = buf + HSES_HEADER_SIZE;
    return 0;
}

int hses_decode_answer(const uint8_t *buf, size_t len, hses_answer *out)
{
    uint16_t n = 0;
    int rc = check_common(buf, len, &n);
    if (rc != 0)
        return rc;
    out->data_size = n;
    out->division = buf[9];
    out->ack = buf[10];
    out->req_id = buf[11];
    out->block = get32(buf + 12);
    out->service = buf[24];
    out->status = buf[25];
    out->added_size = buf[26];
    out->added_status = get16(buf + 28);
    out->data = buf + HSES_HEADER_SIZE;
    return 0;
}

size_t hses_encode_request(uint8_t *out, size_t cap, uint8_t division, uint8_t req_id,
                           uint16_t command, uint16_t instance, uint8_t attribute,
                           uint8_t service, const uint8_t *data, uint16_t n)
{
    if (out == NULL || n > HSES_MAX_DATA || cap < (size_t)HSES_HEADER_SIZE + n)
        return 0;
    put_common(out, n, division, 0, req_id, 0);
    put16(out + 24, command);
    put16(out + 26, instance);
    out[28] = attribute;
    out[29] = service;
    put16(out + 30, 0);
    if (n > 0)
        memcpy(out + HSES_HEADER_SIZE, data, n);
    return (size_t)HSES_HEADER_SIZE + n;
}

size_t hses_encode_answer(uint8_t *out, size_t cap, const hses_request *req, uint8_t status,
                          uint16_t added_status, const uint8_t *data, uint16_t n)
{
    if (out == NULL || req == NULL || n > HSES_MAX_DATA || cap < (size_t)HSES_HEADER_SIZE + n)
        return 0;
    put_common(out, n, req->division, 1, req->req_id, HSES_BLOCK_ANSWER);
    out[24] = (uint8_t)(req->service + 0x80);
    out[25] = status;
    out[26] = status == HSES_STATUS_OK ? 0 : 1; /* added status size in words */
    out[27] = 0;
    put16(out + 28, status == HSES_STATUS_OK ? 0 : added_status);
    put16(out + 30, 0);
    if (n > 0)
        memcpy(out + HSES_HEADER_SIZE, data, n);
    return (size_t)HSES_HEADER_SIZE + n;
}

void hses_encode_position(uint8_t out[HSES_POS_BLOCK_SIZE], const hses_position *p)
{
    int k;
    put32(out + 0, p->type);
    put32(out + 4, p->figure);
    put32(out + 8, p->tool);
    put32(out + 12, p->user);
    put32(out + 16, p->ext_figure);
    for (k = 0; k < 8; ++k)
        put32(out + 20 + 4 * k, (uint32_t)p->axis[k]);
}

void hses_decode_position(const uint8_t in[HSES_POS_BLOCK_SIZE], hses_position *p)
{
    int k;
    p->type = get32(in + 0);
    p->figure = get32(in + 4);
    p->tool = get32(in + 8);
    p->user = get32(in + 12);
    p->ext_figure = get32(in + 16);
    for (k = 0; k < 8; ++k)
        p->axis[k] = (int32_t)get32(in + 20 + 4 * k);
}

/* ---------------------------------------------------------------- execution on the host */

static int dtype_from_hses(uint32_t t, int *dtype)
{
    switch (t) {
    case HSES_POS_PULSE: *dtype = MP_PULSE_DTYPE; return 0;
    case HSES_POS_BASE: *dtype = MP_BASE_DTYPE; return 0;
    case HSES_POS_ROBOT: *dtype = MP_ROBO_DTYPE; return 0;
    case HSES_POS_USER: *dtype = MP_USER_DTYPE; return 0;
    default: return -1; /* tool frame (19) cannot be stored in a position variable here */
    }
}

static uint32_t dtype_to_hses(int dtype)
{
    switch (dtype) {
    case MP_BASE_DTYPE: return HSES_POS_BASE;
    case MP_ROBO_DTYPE: return HSES_POS_ROBOT;
    case MP_USER_DTYPE: return HSES_POS_USER;
    default: return HSES_POS_PULSE;
    }
}

#define ANSWER(st, add, d, n) hses_encode_answer(ans, cap, &rq, (st), (add), (d), (uint16_t)(n))
#define FAIL(add) ANSWER(HSES_STATUS_ERROR, (add), NULL, 0)

size_t hses_handle(const uint8_t *req, size_t len, uint8_t *ans, size_t cap)
{
    hses_request rq;
    uint8_t data[HSES_MAX_DATA];
    int rc = hses_decode_request(req, len, &rq);

    if (rc == HSES_E_SHORT || rc == HSES_E_MAGIC || rc == HSES_E_HEADER_SIZE)
        return 0; /* not HSES: no answer */
    if (rc == HSES_E_DATA_SIZE) {
        /* header readable, length wrong: answer with what the header says */
        if (len < HSES_HEADER_SIZE)
            return 0;
        memset(&rq, 0, sizeof(rq));
        rq.division = req[9];
        rq.req_id = req[11];
        rq.service = req[29];
        return FAIL(HSES_ADD_BAD_DATA);
    }
    if (rq.ack != 0)
        return 0; /* an acknowledgement, not a request */
    if (rq.division != HSES_DIVISION_ROBOT)
        return FAIL(HSES_ADD_BAD_COMMAND);

    switch (rq.command) {
    case HSES_CMD_PVAR: {
        MP_P_VAR_BUFF p;
        hses_position hp;
        int k;
        if (rq.instance >= MP_HOST_NUM_P)
            return FAIL(HSES_ADD_UNDEFINED_PVAR);
        if (rq.service == HSES_SVC_GET_ALL) {
            if (mpHostGetP(rq.instance, &p) != 0)
                return FAIL(HSES_ADD_UNDEFINED_PVAR);
            memset(&hp, 0, sizeof(hp));
            hp.type = dtype_to_hses(p.dtype);
            hp.figure = (uint32_t)p.fig_ctrl;
            hp.tool = (uint32_t)p.tool_no;
            hp.user = (uint32_t)p.uf_no;
            for (k = 0; k < 8; ++k)
                hp.axis[k] = (int32_t)p.data[k];
            hses_encode_position(data, &hp);
            return ANSWER(HSES_STATUS_OK, 0, data, HSES_POS_BLOCK_SIZE);
        }
        if (rq.service == HSES_SVC_SET_ALL) {
            if (rq.data_size != HSES_POS_BLOCK_SIZE)
                return FAIL(HSES_ADD_BAD_DATA);
            hses_decode_position(rq.data, &hp);
            memset(&p, 0, sizeof(p));
            if (dtype_from_hses(hp.type, &p.dtype) != 0)
                return FAIL(HSES_ADD_BAD_DATA);
            p.fig_ctrl = (int)hp.figure;
            p.tool_no = (int)hp.tool;
            p.uf_no = (int)hp.user;
            for (k = 0; k < 8; ++k)
                p.data[k] = hp.axis[k];
            if (p.dtype != MP_PULSE_DTYPE) {
                /* numbers no pose has (X = INT_MAX): refused with an alarm, nothing written */
                static const char axes[6] = {'X', 'Y', 'Z', 'A', 'B', 'C'};
                for (k = 0; k < 6; ++k) {
                    long lim = k < 3 ? BP_PVAR_MAX_POS : BP_PVAR_MAX_ROT;
                    if ((long)p.data[k] > lim || (long)p.data[k] < -lim) {
                        char text[33];
                        snprintf(text, sizeof(text), "HSES P%03u %c OUT OF RANGE",
                                 (unsigned)rq.instance, axes[k]);
                        mpSetAlarm(BP_ALM_PVAR_RANGE, text, (UCHAR)(k + 1));
                        return FAIL(HSES_ADD_BAD_DATA);
                    }
                }
            }
            if (mpHostSetP(rq.instance, &p) != 0)
                return FAIL(HSES_ADD_UNDEFINED_PVAR);
            return ANSWER(HSES_STATUS_OK, 0, NULL, 0);
        }
        return FAIL(HSES_ADD_BAD_SERVICE);
    }
    case HSES_CMD_IO: {
        unsigned long base = (unsigned long)rq.instance * 10UL;
        int bit;
        if (rq.instance == 0 || base + 7 >= MP_HOST_NUM_IO)
            return FAIL(HSES_ADD_BAD_INSTANCE);
        if (rq.attribute != 1)
            return FAIL(HSES_ADD_BAD_SERVICE);
        if (rq.service == HSES_SVC_GET_SINGLE) {
            uint8_t v = 0;
            for (bit = 0; bit < 8; ++bit)
                v |= (uint8_t)((mpHostGetIO(base + (unsigned long)bit) ? 1 : 0) << bit);
            data[0] = v;
            return ANSWER(HSES_STATUS_OK, 0, data, 1);
        }
        if (rq.service == HSES_SVC_SET_SINGLE) {
            if (rq.data_size < 1)
                return FAIL(HSES_ADD_BAD_DATA);
            /* only network inputs 25010-26287 (bytes 2501-2628) are writable from a PC */
            if (rq.instance < 2501 || rq.instance > 2628)
                return FAIL(HSES_ADD_READ_ONLY);
            for (bit = 0; bit < 8; ++bit)
                mpHostSetIO(base + (unsigned long)bit, (rq.data[0] >> bit) & 1);
            return ANSWER(HSES_STATUS_OK, 0, NULL, 0);
        }
        return FAIL(HSES_ADD_BAD_SERVICE);
    }
    case HSES_CMD_BVAR: {
        int v = 0;
        if (rq.instance >= MP_HOST_NUM_B)
            return FAIL(HSES_ADD_BAD_INSTANCE);
        if (rq.attribute != 1)
            return FAIL(HSES_ADD_BAD_SERVICE);
        if (rq.service == HSES_SVC_GET_SINGLE) {
            mpHostGetB(rq.instance, &v);
            data[0] = (uint8_t)v;
            return ANSWER(HSES_STATUS_OK, 0, data, 1);
        }
        if (rq.service == HSES_SVC_SET_SINGLE) {
            if (rq.data_size < 1)
                return FAIL(HSES_ADD_BAD_DATA);
            mpHostSetB(rq.instance, rq.data[0]);
            return ANSWER(HSES_STATUS_OK, 0, NULL, 0);
        }
        return FAIL(HSES_ADD_BAD_SERVICE);
    }
    case HSES_CMD_STATUS: {
        /* bits as decoded by fs100.py get_status(): data1 0x04 auto+continuous, 0x08 running,
         * 0x40 play, 0x80 command remote; data2 0x10 alarm, 0x40 servo on */
        uint32_t d1 = 0x40u | 0x80u;
        uint32_t d2 = 0;
        if (rq.instance != 1)
            return FAIL(HSES_ADD_BAD_INSTANCE);
        if (mpHostGetRunning())
            d1 |= 0x04u | 0x08u;
        if (mpHostAlarmCount() > 0)
            d2 |= 0x10u;
        if (mpHostGetServoOn())
            d2 |= 0x40u;
        if (rq.service == HSES_SVC_GET_ALL) {
            put32(data, d1);
            put32(data + 4, d2);
            return ANSWER(HSES_STATUS_OK, 0, data, 8);
        }
        if (rq.service == HSES_SVC_GET_SINGLE && (rq.attribute == 1 || rq.attribute == 2)) {
            put32(data, rq.attribute == 1 ? d1 : d2);
            return ANSWER(HSES_STATUS_OK, 0, data, 4);
        }
        return FAIL(HSES_ADD_BAD_SERVICE);
    }
    case HSES_CMD_ALARM: {
        /* instance 1..4 = latest alarms; block: u32 code, u32 data, u32 type, 16 bytes time,
         * 32 bytes name (fs100.py get_last_alarm) */
        MP_HOST_ALARM a;
        uint8_t blk[HSES_ALARM_BLOCK_SIZE];
        if (rq.instance < 1 || rq.instance > 4)
            return FAIL(HSES_ADD_BAD_INSTANCE);
        memset(blk, 0, sizeof(blk));
        if (mpHostGetAlarm(rq.instance - 1, &a) == 0) {
            put32(blk, (uint32_t)(uint16_t)a.code);
            put32(blk + 4, a.subcode);
            put32(blk + 8, 1); /* type: the simulator reports every alarm as type 1 */
            memcpy(blk + 12, "2026/01/01 00:00", 16);
            memcpy(blk + 28, a.text, strlen(a.text) < 32 ? strlen(a.text) : 32);
        }
        if (rq.service == HSES_SVC_GET_ALL)
            return ANSWER(HSES_STATUS_OK, 0, blk, HSES_ALARM_BLOCK_SIZE);
        if (rq.service == HSES_SVC_GET_SINGLE) {
            static const int off[6] = {0, 0, 4, 8, 12, 28};
            static const int size[6] = {0, 4, 4, 4, 16, 32};
            if (rq.attribute < 1 || rq.attribute > 5)
                return FAIL(HSES_ADD_BAD_SERVICE);
            return ANSWER(HSES_STATUS_OK, 0, blk + off[rq.attribute], size[rq.attribute]);
        }
        return FAIL(HSES_ADD_BAD_SERVICE);
    }
    default:
        return FAIL(HSES_ADD_BAD_COMMAND);
    }
}
