/* firmware_stub/endpoint.py in C, over the MAVLink C library that mavgen generates at build
 * time (framing, CRC-16/MCRF4XX with CRC_EXTRA, MAVLink 2 signing with its SHA-256). */
#include "fw_endpoint.h"
#include "fw_contract.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#include "fw_mavlink.h"

#define ARMED_MODE (MAV_MODE_FLAG_SAFETY_ARMED | MAV_MODE_FLAG_HIL_ENABLED)
/* DEBUG_FLOAT_ARRAY arrays one answer may hold: the internals, then the budget. */
#define MAX_ARRAYS ((FW_MAX_INTERNALS + FW_DEBUG_ARRAY_LEN - 1) / FW_DEBUG_ARRAY_LEN + 1)

const char *const fw_reject_names[FW_REJ_COUNT] = {
    "bad_frames", "bad_signature", "foreign_id", "foreign_target", "garbage_bytes",
    "gcs_heartbeat", "mavlink1", "param_read_only", "param_refused", "param_set_in_flight",
    "param_set_in_session", "replayed", "unknown_message", "unknown_param", "unsigned",
};

struct fw_endpoint {
    fw_endpoint_config cfg;
    const fw_fcs *fcs;
    float fcs_id;
    mavlink_status_t rx_status, tx_status;
    mavlink_message_t rx_buf, rx_msg;
    mavlink_signing_t signing;
    mavlink_signing_streams_t streams;
    int signing_on;
    /* The ground station's channel (fw_endpoint_gcs_*): a parser and sequence numbers of its
     * own, unsigned, so that nothing a ground station sends reaches the simulator's. */
    mavlink_status_t gcs_rx_status, gcs_tx_status;
    mavlink_message_t gcs_rx_buf, gcs_rx_msg;
    int has_peer;
    uint8_t peer_sys, peer_comp;
    int has_last;
    uint64_t last_usec;            /* time_usec of the last HIL_SENSOR answered */
    uint32_t steps, replayed, stale;
    uint32_t rejected[FW_REJ_COUNT];
    fw_refused_source sources[FW_MAX_SOURCES];
    int n_sources;
    uint32_t other_sources;        /* refusals from sources past FW_MAX_SOURCES */
    char source[FW_SOURCE_LEN];    /* where the bytes being read came from */
    uint64_t source_ms;            /* when, ms since 1970 (0: the platform has no clock) */
    uint32_t partial;              /* bytes of the frame being read */
    /* The answer of the last step, kept to answer a re-sent step again. */
    mavlink_message_t answer[MAX_ARRAYS + 1];
    int n_answer;
    uint8_t answer_bytes[(MAX_ARRAYS + 1) * MAVLINK_MAX_PACKET_LEN];
    size_t answer_len;
    /* The instruction budget of the step being parsed: only the step's own frames count, from
     * their first byte to the estimator fed (a frame split across reads counts in pieces, so the
     * wait between reads, idle time under -icount, is not counted). */
    uint32_t seg_start, pending, parse_ticks;
    uint8_t out[FW_OUT_CAP];
    size_t out_len;
};

static fw_endpoint the_endpoint;

/* A MAVLink char[n] field: NUL-padded, no NUL when all n are used. */
static void char_field(char *dst, const char *src, size_t n)
{
    size_t i = 0;
    for (; i < n && src[i]; i++)
        dst[i] = src[i];
    for (; i < n; i++)
        dst[i] = 0;
}

fw_endpoint *fw_endpoint_instance(void) { return &the_endpoint; }

/* A refusal counted by reason, and by where it came from (the source the host last named) and
 * the ids it claimed (mavhil.sources.RefusedSources). */
static void reject_ids(fw_endpoint *ep, enum fw_reject why, uint32_t n, int has_ids,
                       uint8_t sysid, uint8_t compid)
{
    int i = 0;
    ep->rejected[why] += n;
    for (; i < ep->n_sources; i++) {
        const fw_refused_source *r = &ep->sources[i];
        if (r->reason == why && r->has_ids == has_ids && (!has_ids || (r->sysid == sysid &&
            r->compid == compid)) && strcmp(r->source, ep->source) == 0)
            break;
    }
    if (i == ep->n_sources) {
        fw_refused_source *r;
        if (i >= FW_MAX_SOURCES) {
            ep->other_sources += n;
            return;
        }
        r = &ep->sources[ep->n_sources++];
        memcpy(r->source, ep->source, sizeof r->source);
        r->has_ids = has_ids;
        r->sysid = has_ids ? sysid : 0;
        r->compid = has_ids ? compid : 0;
        r->reason = (uint8_t)why;
        r->first_ms = ep->source_ms;
    }
    ep->sources[i].count += n;
}

static void reject(fw_endpoint *ep, enum fw_reject why, uint32_t n)
{
    reject_ids(ep, why, n, 0, 0, 0);
}

static void reject_msg(fw_endpoint *ep, enum fw_reject why, const mavlink_message_t *m)
{
    reject_ids(ep, why, 1, 1, m->sysid, m->compid);
}

void fw_endpoint_set_source(fw_endpoint *ep, const char *source, uint64_t unix_ms)
{
    snprintf(ep->source, sizeof ep->source, "%s", source);
    ep->source_ms = unix_ms;
}

const fw_refused_source *fw_endpoint_refused(const fw_endpoint *ep, int *n, uint32_t *others)
{
    *n = ep->n_sources;
    *others = ep->other_sources;
    return ep->sources;
}

static uint32_t ticks_now(const fw_endpoint *ep)
{
    return ep->cfg.counter ? ep->cfg.counter->ticks() : 0u;
}

static uint32_t ticks_since(const fw_endpoint *ep, uint32_t start)
{
    return ep->cfg.counter ? (ep->cfg.counter->ticks() - start) & ep->cfg.counter->mask : 0u;
}

void fw_endpoint_init(fw_endpoint *ep, const fw_endpoint_config *cfg)
{
    memset(ep, 0, sizeof *ep);
    ep->cfg = *cfg;
    snprintf(ep->source, sizeof ep->source, "link");
    ep->fcs = fw_core_fcs(cfg->core);
    for (int i = 0; i < fw_fcs_count(); i++)
        if (fw_fcs_at(i) == ep->fcs)
            ep->fcs_id = (float)i;
    if (cfg->signing_key) {
        memcpy(ep->signing.secret_key, cfg->signing_key, sizeof ep->signing.secret_key);
        ep->signing.flags = MAVLINK_SIGNING_FLAG_SIGN_OUTGOING;
        ep->signing.link_id = 0;
        ep->signing.timestamp = cfg->signing_timestamp;
        ep->signing.accept_unsigned_callback = NULL; /* unsigned frames are refused */
        ep->rx_status.signing = ep->tx_status.signing = &ep->signing;
        ep->rx_status.signing_streams = ep->tx_status.signing_streams = &ep->streams;
        ep->signing_on = 1;
    }
}

/* mavlink_msg_*_pack_status finalises into ep->tx_status: sequence number, signature. */
static void emit(fw_endpoint *ep, const mavlink_message_t *msg)
{
    if (ep->out_len + MAVLINK_MAX_PACKET_LEN <= sizeof ep->out)
        ep->out_len += mavlink_msg_to_send_buffer(ep->out + ep->out_len, msg);
}

/* A message packed before (cached) packed again: a fresh sequence number and signature. */
static void refinalize(fw_endpoint *ep, mavlink_message_t *msg)
{
    const mavlink_msg_entry_t *e = mavlink_get_msg_entry(msg->msgid);
    mavlink_finalize_message_buffer(msg, FW_SYSID, FW_COMPID, &ep->tx_status, e->min_msg_len,
                                    e->max_msg_len, e->crc_extra);
}

static void heartbeat_msg(fw_endpoint *ep)
{
    mavlink_message_t msg;
    mavlink_msg_heartbeat_pack_status(FW_SYSID, FW_COMPID, &ep->tx_status, &msg,
                                      MAV_TYPE_QUADROTOR, MAV_AUTOPILOT_GENERIC,
                                      ARMED_MODE | MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 0,
                                      MAV_STATE_ACTIVE);
    emit(ep, &msg);
}

size_t fw_endpoint_heartbeat(fw_endpoint *ep, const uint8_t **out)
{
    ep->out_len = 0;
    heartbeat_msg(ep);
    *out = ep->out;
    return ep->out_len;
}

int fw_endpoint_has_peer(const fw_endpoint *ep) { return ep->has_peer; }
int fw_endpoint_partial(const fw_endpoint *ep) { return ep->partial > 0; }

void fw_endpoint_line_quiet(fw_endpoint *ep)
{
    if (ep->partial) {
        reject(ep, FW_REJ_GARBAGE_BYTES, ep->partial);
        ep->partial = 0;
        ep->rx_status.parse_state = MAVLINK_PARSE_STATE_IDLE; /* signing streams are kept */
    }
}

/* ---- the step ------------------------------------------------------------------------------ */

/* The step's answer into the reply, if it fits: lockstep keeps one step in flight, so only a
 * burst of duplicated frames in one read could fill FW_OUT_CAP; what does not fit is not sent,
 * and the host's re-send of the step is answered from the cache. */
static void append_answer(fw_endpoint *ep)
{
    if (ep->out_len + ep->answer_len > sizeof ep->out)
        return;
    memcpy(ep->out + ep->out_len, ep->answer_bytes, ep->answer_len);
    ep->out_len += ep->answer_len;
}

static void control(fw_endpoint *ep, uint64_t time_usec)
{
    float motors[4], controls[16] = {0};
    float vals[FW_MAX_INTERNALS];
    fw_wrench w = {0};
    uint32_t t0 = ticks_now(ep), control_ticks, pack_ticks;
    int armed = fw_core_control(ep->cfg.core, motors, &w);
    int n_vals = ep->cfg.internals ? fw_core_internals(ep->cfg.core, vals) : 0;
    control_ticks = ticks_since(ep, t0);
    t0 = ticks_now(ep);
    ep->steps++;
    ep->n_answer = 0;
    for (int k = 0; k * FW_DEBUG_ARRAY_LEN < n_vals; k++) {
        float data[FW_DEBUG_ARRAY_LEN];
        char name[10] = {0};
        for (int i = 0; i < FW_DEBUG_ARRAY_LEN; i++) {
            int j = k * FW_DEBUG_ARRAY_LEN + i;
            /* NaN, "no signal", not 0 in unused slots (as firmware_stub) */
            data[i] = j < n_vals ? vals[j] : NAN;
        }
        char_field(name, ep->fcs->name, sizeof name);
        mavlink_msg_debug_float_array_pack_status(FW_SYSID, FW_COMPID, &ep->tx_status,
                                                  &ep->answer[ep->n_answer++], time_usec, name,
                                                  (uint16_t)k, data);
    }
    /* The budget goes before HIL_ACTUATOR_CONTROLS but is packed after it, once the packing is
     * measured: it takes the sequence number and signing timestamp reserved here, so both stay
     * increasing in the order the frames are sent. */
    uint8_t budget_seq = ep->tx_status.current_tx_seq;
    uint64_t budget_stamp = ep->signing.timestamp;
    if (ep->cfg.counter) {
        ep->tx_status.current_tx_seq++;
        ep->signing.timestamp++;
    }
    memcpy(controls, motors, sizeof motors);
    controls[4] = w.u_z;
    controls[5] = w.u_phi;
    controls[6] = w.u_theta;
    controls[7] = w.u_psi;
    mavlink_message_t act;
    mavlink_msg_hil_actuator_controls_pack_status(
        FW_SYSID, FW_COMPID, &ep->tx_status, &act, time_usec, controls,
        armed ? ARMED_MODE : MAV_MODE_FLAG_HIL_ENABLED, HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP);
    pack_ticks = ticks_since(ep, t0);
    if (ep->cfg.counter) {
        /* Before HIL_ACTUATOR_CONTROLS, whose arrival completes the step for the host. Its own
         * packing is not in the pack figure: it is packed after it is measured. */
        float data[FW_DEBUG_ARRAY_LEN];
        float per = ep->cfg.counter->ticks_per_instruction;
        for (int i = 0; i < FW_DEBUG_ARRAY_LEN; i++)
            data[i] = NAN;
        data[0] = roundf((float)ep->parse_ticks / per);
        data[1] = roundf((float)control_ticks / per);
        data[2] = roundf((float)pack_ticks / per);
        uint8_t next_seq = ep->tx_status.current_tx_seq;
        uint64_t next_stamp = ep->signing.timestamp;
        ep->tx_status.current_tx_seq = budget_seq;
        ep->signing.timestamp = budget_stamp;
        mavlink_msg_debug_float_array_pack_status(FW_SYSID, FW_COMPID, &ep->tx_status,
                                                  &ep->answer[ep->n_answer++], time_usec,
                                                  FW_BUDGET_NAME, 0, data);
        ep->tx_status.current_tx_seq = next_seq;
        ep->signing.timestamp = next_stamp;
    }
    ep->answer[ep->n_answer++] = act;
    ep->answer_len = 0;
    for (int k = 0; k < ep->n_answer; k++)
        ep->answer_len += mavlink_msg_to_send_buffer(ep->answer_bytes + ep->answer_len,
                                                     &ep->answer[k]);
    append_answer(ep);
}

static void answer_again(fw_endpoint *ep)
{
    ep->replayed++;
    ep->parse_ticks = 0; /* the re-sent step's frames are no step's parsing */
    if (!ep->signing_on) { /* the same bytes: the same sequence numbers, as firmware_stub */
        append_answer(ep);
        return;
    }
    for (int k = 0; k < ep->n_answer; k++) { /* the same bytes again would be a replay */
        refinalize(ep, &ep->answer[k]);
        emit(ep, &ep->answer[k]);
    }
}

/* ---- parameters (docs/link.md, "Parameters"; mavhil/params.py) ----------------------------- */

static int param_count(const fw_endpoint *ep) { return ep->fcs->n_params + 2; }

static void param_entry(const fw_endpoint *ep, int index, char id[16], float *value)
{
    int n = ep->fcs->n_params;
    memset(id, 0, 16);
    if (index < n) {
        char_field(id, ep->fcs->param_names[index], 16);
        *value = fw_core_params(ep->cfg.core)[index];
    } else if (index == n) {
        memcpy(id, "FW_FCS_ID", 9);
        *value = ep->fcs_id;
    } else {
        memcpy(id, "FW_RATE_HZ", 10);
        *value = ep->cfg.rate_hz;
    }
}

/* PARAM_VALUE of one entry, packed with the channel's sequence numbers (tx: the simulator's or
 * the ground station's). */
static void param_value(fw_endpoint *ep, mavlink_status_t *tx, int index)
{
    char id[16];
    float value;
    mavlink_message_t msg;
    param_entry(ep, index, id, &value);
    mavlink_msg_param_value_pack_status(FW_SYSID, FW_COMPID, tx, &msg, id, value,
                                        MAV_PARAM_TYPE_REAL32, (uint16_t)param_count(ep),
                                        (uint16_t)index);
    emit(ep, &msg);
}

/* param_id as text: char[16], NUL-padded unless all 16 are used. */
static int param_lookup(const fw_endpoint *ep, const char raw[16])
{
    char want[17] = {0}, id[16];
    float value;
    memcpy(want, raw, 16);
    for (int i = 0; i < param_count(ep); i++) {
        param_entry(ep, i, id, &value);
        if (strncmp(id, want, 16) == 0)
            return i;
    }
    return -1;
}

static void param_list(fw_endpoint *ep, mavlink_status_t *tx)
{
    char text[50] = {0};
    mavlink_message_t msg;
    snprintf(text, sizeof text, "pil-fw %s %s %s", ep->cfg.controller, ep->cfg.param_set,
             ep->cfg.impl);
    mavlink_msg_statustext_pack_status(FW_SYSID, FW_COMPID, tx, &msg, MAV_SEVERITY_INFO, text,
                                       0, 0);
    emit(ep, &msg);
    for (int i = 0; i < param_count(ep); i++)
        param_value(ep, tx, i);
}

static void param_read(fw_endpoint *ep, mavlink_status_t *tx, int index, const char id[16])
{
    if (index < 0)
        index = param_lookup(ep, id);
    if (index < 0 || index >= param_count(ep)) {
        reject(ep, FW_REJ_UNKNOWN_PARAM, 1);
        return;
    }
    param_value(ep, tx, index);
}

/* from_gcs: on the ground station's channel, where PARAM_SET is taken only while no simulator
 * has shaken hands (once one has, the gains are that session's). */
static void param_set(fw_endpoint *ep, mavlink_status_t *tx, int from_gcs, const char id[16],
                      float value)
{
    int index = param_lookup(ep, id);
    if (index < 0) {
        reject(ep, FW_REJ_UNKNOWN_PARAM, 1);
        return;
    }
    if (index >= ep->fcs->n_params)
        reject(ep, FW_REJ_PARAM_READ_ONLY, 1);
    else if (ep->steps) /* the controller is flying: its gains stay as they are */
        reject(ep, FW_REJ_PARAM_SET_IN_FLIGHT, 1);
    else if (from_gcs && ep->has_peer) /* the simulator has read what it flies */
        reject(ep, FW_REJ_PARAM_SET_IN_SESSION, 1);
    else if (fw_core_set_param(ep->cfg.core, ep->fcs->param_names[index], value) != 0)
        reject(ep, FW_REJ_PARAM_REFUSED, 1); /* a value the controller refuses: the old stays */
    param_value(ep, tx, index);
}

/* ---- one message --------------------------------------------------------------------------- */

/* One of the step's frames is parsed and in the estimator: its instructions join the step's. */
static void step_frame_parsed(fw_endpoint *ep)
{
    ep->parse_ticks += ep->pending + ticks_since(ep, ep->seg_start);
    ep->pending = 0;
}

static int stale(fw_endpoint *ep, uint64_t time_usec)
{
    if (ep->has_last && time_usec < ep->last_usec) {
        ep->stale++;
        return 1;
    }
    return 0;
}

static void handle(fw_endpoint *ep, const mavlink_message_t *m)
{
    fw_core *c = ep->cfg.core;
    if (m->magic == MAVLINK_STX_MAVLINK1) { /* both sides speak MAVLink 2 only */
        reject_msg(ep, FW_REJ_MAVLINK1, m);
        return;
    }
    if (m->msgid == MAVLINK_MSG_ID_HEARTBEAT) {
        if (!ep->has_peer) {
            /* a ground station (QGroundControl, MAVSDK, MAVProxy) never captures the autopilot:
             * mavhil.contract.may_be_simulator */
            if (mavlink_msg_heartbeat_get_type(m) == MAV_TYPE_GCS) {
                reject(ep, FW_REJ_GCS_HEARTBEAT, 1);
                return;
            }
            ep->has_peer = 1;
            ep->peer_sys = m->sysid;
            ep->peer_comp = m->compid;
            heartbeat_msg(ep);
        } else if (m->sysid != ep->peer_sys || m->compid != ep->peer_comp) {
            reject_msg(ep, FW_REJ_FOREIGN_ID, m);
        }
        return;
    }
    /* only the simulator we shook hands with steers this autopilot */
    if (!ep->has_peer || m->sysid != ep->peer_sys || m->compid != ep->peer_comp) {
        reject_msg(ep, FW_REJ_FOREIGN_ID, m);
        return;
    }
    switch (m->msgid) {
    case MAVLINK_MSG_ID_HIL_SENSOR: {
        uint64_t t = mavlink_msg_hil_sensor_get_time_usec(m);
        if (ep->has_last && t == ep->last_usec) { /* re-sent or duplicated: computed once */
            answer_again(ep);
            return;
        }
        if (stale(ep, t))
            return;
        fw_est_sensor(c, mavlink_msg_hil_sensor_get_xgyro(m), mavlink_msg_hil_sensor_get_ygyro(m),
                      mavlink_msg_hil_sensor_get_zgyro(m));
        ep->has_last = 1;
        ep->last_usec = t;
        step_frame_parsed(ep);
        control(ep, t);
        ep->parse_ticks = 0;
        return;
    }
    case MAVLINK_MSG_ID_HIL_GPS: {
        mavlink_hil_gps_t g;
        mavlink_msg_hil_gps_decode(m, &g);
        if (!stale(ep, g.time_usec)) {
            fw_est_gps(c, g.lat, g.lon, g.alt, g.vn, g.ve, g.vd);
            step_frame_parsed(ep);
        }
        return;
    }
    case MAVLINK_MSG_ID_HIL_STATE_QUATERNION: {
        mavlink_hil_state_quaternion_t s;
        mavlink_msg_hil_state_quaternion_decode(m, &s);
        if (!stale(ep, s.time_usec)) {
            float q[4]; /* out of the packed struct: the FPU's loads want aligned floats */
            memcpy(q, s.attitude_quaternion, sizeof q);
            fw_est_attitude(c, q);
            step_frame_parsed(ep);
        }
        return;
    }
    case MAVLINK_MSG_ID_SET_POSITION_TARGET_LOCAL_NED: {
        mavlink_set_position_target_local_ned_t t;
        mavlink_msg_set_position_target_local_ned_decode(m, &t);
        if (t.target_system != FW_SYSID) {
            reject_msg(ep, FW_REJ_FOREIGN_TARGET, m);
            return;
        }
        const float pos[3] = {t.x, t.y, t.z}, vel[3] = {t.vx, t.vy, t.vz};
        const float acc[3] = {t.afx, t.afy, t.afz};
        fw_est_target(c, pos, vel, acc, t.yaw, t.yaw_rate);
        step_frame_parsed(ep);
        return;
    }
    case MAVLINK_MSG_ID_SET_GPS_GLOBAL_ORIGIN: {
        mavlink_set_gps_global_origin_t o;
        mavlink_msg_set_gps_global_origin_decode(m, &o);
        if (o.target_system != FW_SYSID) {
            reject_msg(ep, FW_REJ_FOREIGN_TARGET, m);
            return;
        }
        fw_est_origin(c, o.latitude, o.longitude, o.altitude);
        return;
    }
    case MAVLINK_MSG_ID_PARAM_REQUEST_LIST:
        if (mavlink_msg_param_request_list_get_target_system(m) != FW_SYSID)
            reject_msg(ep, FW_REJ_FOREIGN_TARGET, m);
        else
            param_list(ep, &ep->tx_status);
        return;
    case MAVLINK_MSG_ID_PARAM_REQUEST_READ: {
        mavlink_param_request_read_t r;
        mavlink_msg_param_request_read_decode(m, &r);
        if (r.target_system != FW_SYSID)
            reject_msg(ep, FW_REJ_FOREIGN_TARGET, m);
        else
            param_read(ep, &ep->tx_status, r.param_index, r.param_id);
        return;
    }
    case MAVLINK_MSG_ID_PARAM_SET: {
        mavlink_param_set_t s;
        mavlink_msg_param_set_decode(m, &s);
        if (s.target_system != FW_SYSID)
            reject_msg(ep, FW_REJ_FOREIGN_TARGET, m);
        else
            param_set(ep, &ep->tx_status, 0, s.param_id, s.param_value);
        return;
    }
    default:
        return;
    }
}

/* Why the C library refused a frame, in firmware_stub's words (mavhil's classify_bad). */
static void refused(fw_endpoint *ep, uint8_t framing, const mavlink_message_t *m)
{
    if (m->magic == MAVLINK_STX_MAVLINK1)
        reject_msg(ep, FW_REJ_MAVLINK1, m);
    else if (framing == MAVLINK_FRAMING_BAD_CRC && mavlink_get_msg_entry(m->msgid))
        reject(ep, FW_REJ_BAD_FRAMES, 1); /* no ids: the frame cannot be read */
    else if (framing == MAVLINK_FRAMING_BAD_CRC)
        reject_msg(ep, FW_REJ_UNKNOWN_MESSAGE, m); /* of another dialect: its ids read */
    else if (!(m->incompat_flags & MAVLINK_IFLAG_SIGNED))
        reject_msg(ep, FW_REJ_UNSIGNED, m);
    else if (ep->signing.last_status == MAVLINK_SIGNING_STATUS_REPLAY ||
             ep->signing.last_status == MAVLINK_SIGNING_STATUS_OLD_TIMESTAMP)
        reject_msg(ep, FW_REJ_REPLAYED, m); /* signed with the key, timestamp not newer */
    else
        reject_msg(ep, FW_REJ_BAD_SIGNATURE, m);
}

size_t fw_endpoint_receive(fw_endpoint *ep, const uint8_t *data, size_t n, const uint8_t **out)
{
    ep->out_len = 0;
    ep->seg_start = ticks_now(ep);
    for (size_t i = 0; i < n; i++) {
        uint8_t ch = data[i];
        uint8_t idle = ep->rx_status.parse_state <= MAVLINK_PARSE_STATE_IDLE;
        if (idle && ch != MAVLINK_STX && ch != MAVLINK_STX_MAVLINK1) {
            reject(ep, FW_REJ_GARBAGE_BYTES, 1);
            continue;
        }
        if (idle) { /* a frame starts */
            ep->seg_start = ticks_now(ep);
            ep->pending = 0;
        }
        uint8_t framing = mavlink_frame_char_buffer(&ep->rx_buf, &ep->rx_status, ch, &ep->rx_msg,
                                                    NULL);
        ep->partial = ep->rx_status.parse_state <= MAVLINK_PARSE_STATE_IDLE ? 0 : ep->partial + 1;
        if (framing == MAVLINK_FRAMING_OK)
            handle(ep, &ep->rx_msg);
        else if (framing != MAVLINK_FRAMING_INCOMPLETE)
            refused(ep, framing, &ep->rx_msg);
    }
    if (ep->partial) /* the frame goes on in the next read */
        ep->pending += ticks_since(ep, ep->seg_start);
    *out = ep->out;
    return ep->out_len;
}

/* ---- the signing state across sessions (mavhil.signing.SigningStamps; the host keeps it) ---- */

uint64_t fw_endpoint_signing_timestamp(const fw_endpoint *ep) { return ep->signing.timestamp; }

int fw_endpoint_signing_stream(const fw_endpoint *ep, int i, uint8_t ids[3], uint64_t *stamp)
{
    uint8_t t8[8] = {0};
    if (!ep->signing_on || i < 0 || i >= ep->streams.num_signing_streams)
        return 0;
    ids[0] = ep->streams.stream[i].link_id;
    ids[1] = ep->streams.stream[i].sysid;
    ids[2] = ep->streams.stream[i].compid;
    memcpy(t8, ep->streams.stream[i].timestamp_bytes, 6); /* little-endian, as the library */
    *stamp = 0;
    for (int k = 5; k >= 0; k--)
        *stamp = *stamp << 8 | t8[k];
    return 1;
}

int fw_endpoint_signing_restore(fw_endpoint *ep, uint64_t own, int n, const uint8_t (*ids)[3],
                                const uint64_t *stamps)
{
    if (!ep->signing_on)
        return 0;
    if (ep->signing.timestamp < own + 1)
        ep->signing.timestamp = own + 1;
    for (int j = 0; j < n; j++) {
        int i = 0;
        uint64_t held = 0;
        for (; i < ep->streams.num_signing_streams; i++)
            if (ep->streams.stream[i].link_id == ids[j][0] &&
                ep->streams.stream[i].sysid == ids[j][1] && ep->streams.stream[i].compid == ids[j][2])
                break;
        if (i == ep->streams.num_signing_streams) {
            if (i >= MAVLINK_MAX_SIGNING_STREAMS)
                return -1;
            ep->streams.num_signing_streams++;
            ep->streams.stream[i].link_id = ids[j][0];
            ep->streams.stream[i].sysid = ids[j][1];
            ep->streams.stream[i].compid = ids[j][2];
        } else {
            uint8_t ignored[3];
            fw_endpoint_signing_stream(ep, i, ignored, &held);
        }
        for (int k = 0; k < 6; k++)
            ep->streams.stream[i].timestamp_bytes[k] =
                (uint8_t)((stamps[j] > held ? stamps[j] : held) >> (8 * k));
    }
    return 0;
}

void fw_endpoint_stamps_key_id(const uint8_t key[32], char out[17])
{
    static const char hex[] = "0123456789abcdef";
    static const char label[] = "mavhil signing stamps";
    mavlink_sha256_ctx ctx;
    uint8_t first6[6];
    mavlink_sha256_init(&ctx);
    mavlink_sha256_update(&ctx, label, sizeof label - 1);
    mavlink_sha256_update(&ctx, key, 32);
    /* the library gives the first 48 bits; the whole digest is then in its state, word by
     * word (big-endian): the first 64 bits are words 0 and 1 */
    mavlink_sha256_final_48(&ctx, first6);
    for (int k = 0; k < 8; k++) {
        uint8_t b = (uint8_t)(ctx.counter[k / 4] >> (24 - 8 * (k % 4)));
        out[2 * k] = hex[b >> 4];
        out[2 * k + 1] = hex[b & 15];
    }
    out[16] = 0;
}

int fw_frame_ids(const uint8_t *data, size_t n, uint8_t *sysid, uint8_t *compid)
{
    static mavlink_status_t status;
    static mavlink_message_t buf, msg;
    memset(&status, 0, sizeof status); /* no signing: a signed frame is read without the key */
    for (size_t i = 0; i < n; i++)
        if (fw_frame_char_elsewhere(&buf, &status, data[i], &msg) == MAVLINK_FRAMING_OK) {
            *sysid = msg.sysid;
            *compid = msg.compid;
            return 1;
        }
    return 0;
}

/* ---- the ground station's channel (firmware_stub/gcs.py) ------------------------------------ */

size_t fw_endpoint_gcs_heartbeat(fw_endpoint *ep, const uint8_t **out)
{
    mavlink_message_t msg;
    int flying = ep->steps > 0;
    ep->out_len = 0;
    mavlink_msg_heartbeat_pack_status(FW_SYSID, FW_COMPID, &ep->gcs_tx_status, &msg,
                                      MAV_TYPE_QUADROTOR, MAV_AUTOPILOT_GENERIC,
                                      MAV_MODE_FLAG_HIL_ENABLED |
                                          (flying ? MAV_MODE_FLAG_SAFETY_ARMED : 0),
                                      0, flying ? MAV_STATE_ACTIVE : MAV_STATE_STANDBY);
    emit(ep, &msg);
    *out = ep->out;
    return ep->out_len;
}

static int for_us(uint8_t target_system) { return target_system == 0 || target_system == FW_SYSID; }

static void gcs_handle(fw_endpoint *ep, const mavlink_message_t *m)
{
    mavlink_status_t *tx = &ep->gcs_tx_status;
    if (m->magic == MAVLINK_STX_MAVLINK1)
        return;
    switch (m->msgid) {
    case MAVLINK_MSG_ID_PARAM_REQUEST_LIST:
        if (for_us(mavlink_msg_param_request_list_get_target_system(m)))
            param_list(ep, tx);
        return;
    case MAVLINK_MSG_ID_PARAM_REQUEST_READ: {
        mavlink_param_request_read_t r;
        mavlink_msg_param_request_read_decode(m, &r);
        if (for_us(r.target_system))
            param_read(ep, tx, r.param_index, r.param_id);
        return;
    }
    case MAVLINK_MSG_ID_PARAM_SET: {
        mavlink_param_set_t s;
        mavlink_msg_param_set_decode(m, &s);
        if (for_us(s.target_system))
            param_set(ep, tx, 1, s.param_id, s.param_value);
        return;
    }
    case MAVLINK_MSG_ID_COMMAND_LONG:
    case MAVLINK_MSG_ID_COMMAND_INT: {
        uint16_t command;
        uint8_t target;
        mavlink_message_t ack;
        if (m->msgid == MAVLINK_MSG_ID_COMMAND_LONG) {
            command = mavlink_msg_command_long_get_command(m);
            target = mavlink_msg_command_long_get_target_system(m);
        } else {
            command = mavlink_msg_command_int_get_command(m);
            target = mavlink_msg_command_int_get_target_system(m);
        }
        if (!for_us(target))
            return;
        mavlink_msg_command_ack_pack_status(FW_SYSID, FW_COMPID, tx, &ack, command,
                                            MAV_RESULT_UNSUPPORTED, 0, 0, m->sysid, m->compid);
        emit(ep, &ack);
        return;
    }
    default:
        return;
    }
}

size_t fw_endpoint_gcs_receive(fw_endpoint *ep, const uint8_t *data, size_t n,
                               const uint8_t **out)
{
    ep->out_len = 0;
    for (size_t i = 0; i < n; i++)
        if (fw_frame_char_elsewhere(&ep->gcs_rx_buf, &ep->gcs_rx_status, data[i],
                                    &ep->gcs_rx_msg) == MAVLINK_FRAMING_OK)
            gcs_handle(ep, &ep->gcs_rx_msg);
    *out = ep->out;
    return ep->out_len;
}

size_t fw_endpoint_locked_notice(fw_endpoint *ep, const uint8_t **out)
{
    static const char text[50] = FW_LOCKED_TEXT; /* char[50], NUL-padded */
    mavlink_message_t msg;
    ep->out_len = 0;
    mavlink_msg_statustext_pack_status(FW_SYSID, FW_COMPID, &ep->tx_status, &msg,
                                       MAV_SEVERITY_WARNING, text, 0, 0);
    emit(ep, &msg);
    *out = ep->out;
    return ep->out_len;
}

void fw_endpoint_summary(const fw_endpoint *ep, uint32_t foreign_address, char *buf, size_t cap)
{
    size_t len = (size_t)snprintf(buf, cap, "pil-fw: %lu steps answered, %lu answered again, "
                                  "%lu stale dropped; rejected: ", (unsigned long)ep->steps,
                                  (unsigned long)ep->replayed, (unsigned long)ep->stale);
    int any = 0;
    for (int k = 0; k < FW_REJ_COUNT; k++) {
        /* foreign_address (the port's count) sorts just before foreign_id */
        if (k == FW_REJ_FOREIGN_ID && foreign_address && len < cap)
            len += (size_t)snprintf(buf + len, cap - len, "%sforeign_address %lu",
                                    any++ ? ", " : "", (unsigned long)foreign_address);
        if (ep->rejected[k] && len < cap)
            len += (size_t)snprintf(buf + len, cap - len, "%s%s %lu", any++ ? ", " : "",
                                    fw_reject_names[k], (unsigned long)ep->rejected[k]);
    }
    if (!any && len < cap)
        snprintf(buf + len, cap - len, "none");
}
