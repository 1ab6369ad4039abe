/* pil-fw in C for the host: the same flags, banner, exit codes and one-line errors as
 * firmware_stub/main.py, over a UDP socket or a serial device (a pty in tests); --peer pins it
 * to one simulator, a simulator it does not hear is told it is locked; --gcs gives ground
 * stations a port of their own (HEARTBEAT and the parameter protocol); with --signing-key the
 * signing timestamps persist beside the key (mavhil.signing.SigningStamps's file). */
#define _GNU_SOURCE
#include <errno.h>
#include <fcntl.h>
#include <arpa/inet.h>
#include <netdb.h>
#include <netinet/in.h>
#include <sched.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/file.h>
#include <sys/select.h>
#include <sys/socket.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include "fw_app.h"
#include "fw_contract.h"

#define QUIET_S 0.01   /* a frame still half-read after this long without a byte is dropped */
#define SPIN_S 0.0005  /* poll this long before sleeping in select (mavhil/ports.py) */
#define MAX_GCS 4      /* --gcs ports */
#define MAX_CLIENTS 8  /* ground stations one udpin port answers */
#define RECV_MAX 64    /* datagrams read from a ground-station port per turn (mavhil/ports.py) */
#define SAVE_PERIOD_S 60.0 /* signing timestamps saved at least this often (the signing spec) */
#define MAX_STREAMS 64 /* signing streams a stamps file may hold */

static volatile sig_atomic_t stop;
static void on_signal(int sig) { (void)sig; stop = 1; }

static double monotonic(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + (double)ts.tv_nsec * 1e-9;
}

static int read_file(const char *path, char *buf, int cap, char *err, int err_len)
{
    FILE *fh = fopen(path, "rb");
    size_t n;
    if (!fh) {
        snprintf(err, (size_t)err_len, "%s", strerror(errno));
        return -1;
    }
    n = fread(buf, 1, (size_t)cap - 1, fh);
    fclose(fh);
    buf[n] = 0;
    return (int)n;
}

/* mavhil/ports.py's wait_readable: a short poll, then select(); on fd, or on either of fd and
 * also (also < 0: fd alone). */
static int wait_readable(int fd, int also, double timeout)
{
    fd_set set;
    struct timeval tv = {0, 0};
    double end = monotonic() + (timeout < SPIN_S ? timeout : SPIN_S), rest;
    int top = (also > fd ? also : fd) + 1;
    for (;;) {
        FD_ZERO(&set);
        FD_SET(fd, &set);
        if (also >= 0)
            FD_SET(also, &set);
        if (select(top, &set, NULL, NULL, &tv) > 0)
            return 1;
        if (monotonic() >= end)
            break;
        sched_yield();
    }
    rest = timeout - SPIN_S;
    if (rest <= 0)
        return 0;
    tv.tv_sec = (time_t)rest;
    tv.tv_usec = (suseconds_t)((rest - (double)tv.tv_sec) * 1e6);
    FD_ZERO(&set);
    FD_SET(fd, &set);
    if (also >= 0)
        FD_SET(also, &set);
    return select(top, &set, NULL, NULL, &tv) > 0;
}

/* Who was refused for where it came from (mavhil.sources.RefusedSources, foreign_address): the
 * address, the ids its first datagram claimed, how many, when the first came. */
#define MAX_SOURCES 64
typedef struct {
    struct sockaddr_in addr;
    int has_ids;
    uint8_t sysid, compid;
    unsigned long count;
    struct timespec first;
} source_t;

typedef struct {
    int fd, udp, locked, has_sender, has_refused;
    int conn; /* UDP, once locked: a socket on fd's address connected to the peer, or -1 */
    source_t sources[MAX_SOURCES];
    int n_sources;
    unsigned long others;
    struct sockaddr_in peer, sender;
    struct sockaddr_in refused; /* the last sender refused since the loop last told one */
    unsigned long foreign;
    char describe[300];
} port_t;

/* HOST:PORT as the IPv4 address a datagram's sender is compared with (mavhil.ports.resolve): a
 * name is resolved once, here. 0, or -1 with the reason in err. */
static int resolve(const char *text, struct sockaddr_in *out, char *err, int err_len)
{
    const char *colon = strrchr(text, ':'), *p;
    char host[256];
    long port;
    struct addrinfo hints = {0}, *found = NULL;
    int rc;
    if (colon)
        for (p = colon + 1; *p; p++)
            if (*p < '0' || *p > '9')
                colon = NULL;
    port = colon && colon[1] && strlen(colon + 1) < 7 ? strtol(colon + 1, NULL, 10) : 0;
    if (!colon || port <= 0 || port >= 65536 || (size_t)(colon - text) >= sizeof host) {
        snprintf(err, (size_t)err_len, "must be HOST:PORT, got '%s'", text);
        return -1;
    }
    snprintf(host, sizeof host, "%.*s", (int)(colon - text), text);
    hints.ai_family = AF_INET;
    hints.ai_socktype = SOCK_DGRAM;
    rc = getaddrinfo(*host ? host : "127.0.0.1", colon + 1, &hints, &found);
    if (rc != 0) {
        snprintf(err, (size_t)err_len, "cannot resolve '%.120s' to an IPv4 address (%s)", host,
                 gai_strerror(rc));
        return -1;
    }
    *out = *(struct sockaddr_in *)found->ai_addr;
    freeaddrinfo(found);
    return 0;
}

static int same_address(const struct sockaddr_in *a, const struct sockaddr_in *b)
{
    return a->sin_addr.s_addr == b->sin_addr.s_addr && a->sin_port == b->sin_port;
}

static int udp_open(port_t *p, const char *host, long port, char *err, int err_len)
{
    struct sockaddr_in a = {0};
    struct addrinfo hints = {0}, *found = NULL;
    socklen_t len = sizeof a;
    hints.ai_family = AF_INET;
    hints.ai_socktype = SOCK_DGRAM;
    if (port < 0 || port > 65535 || getaddrinfo(host, NULL, &hints, &found) != 0) {
        snprintf(err, (size_t)err_len, "cannot bind UDP %s:%ld: no such address", host, port);
        return -1;
    }
    a = *(struct sockaddr_in *)found->ai_addr; /* a name, as Python's socket takes one */
    freeaddrinfo(found);
    a.sin_port = htons((uint16_t)port);
    p->fd = socket(AF_INET, SOCK_DGRAM, 0);
    if (p->fd < 0 || bind(p->fd, (struct sockaddr *)&a, sizeof a) != 0) {
        int e = errno;
        snprintf(err, (size_t)err_len, "cannot bind UDP %s:%ld: %s%s", host, port, strerror(e),
                 e == EADDRINUSE ? " (another program holds that port)" : "");
        return -1;
    }
    fcntl(p->fd, F_SETFL, O_NONBLOCK);
    getsockname(p->fd, (struct sockaddr *)&a, &len);
    p->udp = 1;
    snprintf(p->describe, sizeof p->describe, "udp %s:%u", inet_ntoa(a.sin_addr),
             ntohs(a.sin_port));
    return 0;
}

static speed_t baud_constant(long baud)
{
    static const struct { long baud; speed_t code; } table[] = {
        {9600, B9600}, {19200, B19200}, {38400, B38400}, {57600, B57600}, {115200, B115200},
        {230400, B230400}, {460800, B460800}, {500000, B500000}, {921600, B921600},
        {1000000, B1000000}, {1500000, B1500000}, {2000000, B2000000}, {3000000, B3000000},
        {4000000, B4000000}};
    for (size_t i = 0; i < sizeof table / sizeof table[0]; i++)
        if (table[i].baud == baud)
            return table[i].code;
    return 0;
}

static int serial_open(port_t *p, const char *device, long baud, char *err, int err_len)
{
    struct termios tio;
    speed_t code = baud_constant(baud);
    if (!code) {
        snprintf(err, (size_t)err_len, "cannot open serial port %s: unsupported baud rate %ld",
                 device, baud);
        return -1;
    }
    p->fd = open(device, O_RDWR | O_NOCTTY | O_NONBLOCK);
    if (p->fd < 0) {
        snprintf(err, (size_t)err_len, "cannot open serial port %s: %s", device,
                 strerror(errno));
        return -1;
    }
    if (flock(p->fd, LOCK_EX | LOCK_NB) != 0) { /* as pyserial's exclusive=True */
        snprintf(err, (size_t)err_len, "serial port %s is held by another program (it cannot "
                 "be locked for exclusive use)", device);
        return -1;
    }
    if (tcgetattr(p->fd, &tio) == 0) {
        cfmakeraw(&tio);
        tio.c_cflag |= CLOCAL | CREAD;
        cfsetispeed(&tio, code);
        cfsetospeed(&tio, code);
        tcsetattr(p->fd, TCSANOW, &tio);
    }
    snprintf(p->describe, sizeof p->describe, "serial %s at %ld baud", device, baud);
    return 0;
}

#define FOREIGN_READS 64     /* others' datagrams read at a time (mavhil.ports.FOREIGN_READS) */
#define FLOOD_PAUSE_S 0.002 /* after a full batch of them, the peer's socket alone this long */

/* Once the peer is known (mavhil.ports.PeerSocket): a second socket on the port, SO_REUSEPORT,
 * connected to the peer. The kernel hands it the peer's datagrams and nobody else's, so a flood
 * from another address fills fd's buffer, never the peer's. fd was bound without SO_REUSEPORT
 * (the port was its alone); without the option, or if the kernel refuses, conn stays -1 and fd
 * is read to the end at each receive. */
static void port_lock(port_t *p)
{
    struct sockaddr_in me;
    socklen_t len = sizeof me;
    int one = 1, zero = 0;
    p->locked = 1;
    p->conn = -1;
#ifdef SO_REUSEPORT
    if (getsockname(p->fd, (struct sockaddr *)&me, &len) != 0)
        return;
    p->conn = socket(AF_INET, SOCK_DGRAM, 0);
    if (p->conn < 0)
        return;
    if (setsockopt(p->fd, SOL_SOCKET, SO_REUSEPORT, &one, sizeof one) != 0
        || setsockopt(p->conn, SOL_SOCKET, SO_REUSEPORT, &one, sizeof one) != 0
        || bind(p->conn, (struct sockaddr *)&me, sizeof me) != 0
        || connect(p->conn, (const struct sockaddr *)&p->peer, sizeof p->peer) != 0) {
        close(p->conn);
        p->conn = -1;
        setsockopt(p->fd, SOL_SOCKET, SO_REUSEPORT, &zero, sizeof zero);
        return;
    }
    fcntl(p->conn, F_SETFL, O_NONBLOCK);
#else
    (void)me; (void)len; (void)one; (void)zero;
#endif
}

/* A datagram from anyone but the peer: counted in foreign, by source in sources, the last of
 * them in refused. */
static void port_refuse(port_t *p, const struct sockaddr_in *from, const uint8_t *data,
                        size_t n)
{
    int i = 0;
    while (i < p->n_sources && !same_address(from, &p->sources[i].addr))
        i++;
    if (i == p->n_sources && i < MAX_SOURCES) {
        source_t *s = &p->sources[p->n_sources++];
        s->addr = *from;
        s->has_ids = fw_frame_ids(data, n, &s->sysid, &s->compid);
        clock_gettime(CLOCK_REALTIME, &s->first);
    }
    if (i < MAX_SOURCES)
        p->sources[i].count++;
    else
        p->others++;
    p->foreign++;
    p->refused = *from;
    p->has_refused = 1;
}

/* The peer's datagrams waiting on fd, appended to buf at total (the new total); others' refused;
 * at most limit read (0: until none waits), how many in *n_read. */
static ssize_t read_datagrams(port_t *p, int fd, uint8_t *buf, ssize_t total, size_t cap,
                              int limit, int *n_read)
{
    int count = 0;
    while ((size_t)total < cap && (!limit || count < limit)) {
        struct sockaddr_in from;
        socklen_t len = sizeof from;
        ssize_t n = recvfrom(fd, buf + total, cap - (size_t)total, 0, (struct sockaddr *)&from,
                             &len);
        if (n < 0) /* none waits, or an ICMP refusal of an earlier datagram */
            break;
        count++;
        if (!same_address(&from, &p->peer)) {
            port_refuse(p, &from, buf + total, (size_t)n);
            continue;
        }
        total += n;
    }
    if (n_read)
        *n_read = count;
    return total;
}

/* Bytes that arrived within timeout: on UDP before the handshake one sender's datagram at a
 * time, after it (or from the start, given --peer) every datagram of the peer (others counted
 * in foreign, the last of them in refused). -1: the link failed. */
static ssize_t port_recv(port_t *p, uint8_t *buf, size_t cap, double timeout)
{
    double end;
    int flooded = 0;
    if (!p->udp || !p->locked) {
        ssize_t n;
        struct sockaddr_in from;
        socklen_t len = sizeof from;
        if (!wait_readable(p->fd, -1, timeout))
            return 0;
        if (!p->udp) {
            n = read(p->fd, buf, cap);
            return n < 0 && (errno == EAGAIN || errno == EINTR) ? 0 : n;
        }
        n = recvfrom(p->fd, buf, cap, 0, (struct sockaddr *)&from, &len);
        if (n < 0)
            return 0;
        p->sender = from;
        p->has_sender = 1;
        return n;
    }
    if (p->conn < 0)
        return wait_readable(p->fd, -1, timeout) ? read_datagrams(p, p->fd, buf, 0, cap, 0, NULL)
                                                 : 0;
    end = monotonic() + timeout;
    for (;;) {
        double left = end - monotonic();
        ssize_t total;
        int n_read;
        if (flooded) /* more waits on fd: the peer's socket alone, a while, then both */
            wait_readable(p->conn, -1, left < FLOOD_PAUSE_S ? left : FLOOD_PAUSE_S);
        else
            wait_readable(p->fd, p->conn, left);
        total = read_datagrams(p, p->fd, buf, 0, cap, FOREIGN_READS, &n_read);
        flooded = n_read >= FOREIGN_READS;
        total = read_datagrams(p, p->conn, buf, total, cap, 0, NULL);
        if (total > 0 || monotonic() >= end)
            return total;
    }
}

static int port_send(port_t *p, const uint8_t *data, size_t n)
{
    if (!n)
        return 0;
    if (p->udp) {
        const struct sockaddr_in *to = p->locked ? &p->peer : p->has_sender ? &p->sender : NULL;
        if (p->conn >= 0) /* an unreachable simulator is gone: its silence ends the run */
            send(p->conn, data, n, 0);
        else if (to)
            sendto(p->fd, data, n, 0, (const struct sockaddr *)to, sizeof *to);
        return 0;
    }
    while (n) {
        ssize_t w = write(p->fd, data, n);
        if (w < 0) {
            if (errno == EAGAIN || errno == EINTR) {
                fd_set set;
                struct timeval tv = {1, 0};
                FD_ZERO(&set);
                FD_SET(p->fd, &set);
                if (select(p->fd + 1, NULL, &set, NULL, &tv) <= 0)
                    return -1;
                continue;
            }
            return -1;
        }
        data += w;
        n -= (size_t)w;
    }
    return 0;
}

/* ---- a ground station's port (pil-fw --gcs URL): pymavlink's udpout:, udpin: and udp: ---- */

typedef struct {
    int fd, input;                 /* input: udpin/udp, bound, answers every client heard */
    struct sockaddr_in dest;       /* udpout: where to send */
    struct sockaddr_in clients[MAX_CLIENTS];
    int n_clients;
} gcs_port_t;

static int gcs_open(gcs_port_t *g, const char *url, char *err, int err_len)
{
    static const char *const schemes[] = {"udpout:", "udpin:", "udp:"};
    const char *rest = NULL, *colon;
    char why[FW_ERR_LEN];
    int one = 1;
    for (int i = 0; i < 3 && !rest; i++)
        if (strncmp(url, schemes[i], strlen(schemes[i])) == 0) {
            rest = url + strlen(schemes[i]);
            g->input = i > 0; /* udp: is udpin: (mavutil.mavlink_connection) */
        }
    colon = rest ? strchr(rest, ':') : NULL;
    /* HOST:PORT, one colon (mavutil's mavudp), a port pymavlink accepts */
    if (!colon || colon == rest || colon != strrchr(rest, ':') || !colon[1] ||
        strspn(colon + 1, "0123456789") != strlen(colon + 1) || strlen(colon + 1) > 5 ||
        strtol(colon + 1, NULL, 10) > 65535) {
        snprintf(err, (size_t)err_len, "--gcs: pil-fw in C takes udpout:HOST:PORT, "
                 "udpin:HOST:PORT or udp:HOST:PORT, got '%s'", url);
        return -1;
    }
    if (resolve(rest, &g->dest, why, sizeof why) != 0) {
        snprintf(err, (size_t)err_len, "cannot open %.100s: %.140s", url, why);
        return -1;
    }
    g->fd = socket(AF_INET, SOCK_DGRAM, 0);
    if (g->fd >= 0 && g->input) {
        setsockopt(g->fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one); /* as mavutil */
        if (bind(g->fd, (struct sockaddr *)&g->dest, sizeof g->dest) != 0) {
            snprintf(err, (size_t)err_len, "cannot open %s: %s", url, strerror(errno));
            close(g->fd);
            return -1;
        }
    }
    if (g->fd < 0) {
        snprintf(err, (size_t)err_len, "cannot open %s: %s", url, strerror(errno));
        return -1;
    }
    fcntl(g->fd, F_SETFL, O_NONBLOCK);
    return 0;
}

static void gcs_send(gcs_port_t *g, const uint8_t *data, size_t n)
{
    if (!n) /* a ground station gone away is not the flight's concern: errors ignored */
        return;
    if (!g->input) {
        sendto(g->fd, data, n, 0, (const struct sockaddr *)&g->dest, sizeof g->dest);
        return;
    }
    for (int i = 0; i < g->n_clients; i++)
        sendto(g->fd, data, n, 0, (const struct sockaddr *)&g->clients[i], sizeof g->clients[i]);
}

/* What the ground stations sent since the last turn (at most RECV_MAX datagrams), answered;
 * it goes to the ground station's channel only, never to the simulator's. */
static void gcs_serve(gcs_port_t *g, fw_endpoint *ep, uint8_t *buf, size_t cap)
{
    for (int k = 0; k < RECV_MAX; k++) {
        struct sockaddr_in from;
        socklen_t len = sizeof from;
        const uint8_t *reply;
        size_t n_reply;
        ssize_t n = recvfrom(g->fd, buf, cap, 0, (struct sockaddr *)&from, &len);
        if (n <= 0)
            return;
        if (g->input) {
            int known = 0;
            for (int i = 0; i < g->n_clients; i++)
                known |= same_address(&from, &g->clients[i]);
            if (!known && g->n_clients < MAX_CLIENTS)
                g->clients[g->n_clients++] = from;
        }
        n_reply = fw_endpoint_gcs_receive(ep, buf, (size_t)n, &reply);
        gcs_send(g, reply, n_reply);
    }
}

/* ---- the signing timestamps beside the key (mavhil.signing.SigningStamps, the same file) ---- */

typedef struct {
    char path[4200], key_id[17], error[4400];
    double saved_at;
} stamps_t;

typedef struct {
    uint64_t own;
    int n;
    uint8_t ids[MAX_STREAMS][3];
    uint64_t stamps[MAX_STREAMS];
} stamps_data;

static const char *skip_ws(const char *p)
{
    while (*p == ' ' || *p == '\t' || *p == '\n' || *p == '\r')
        p++;
    return p;
}

/* A JSON string without escapes (what SigningStamps writes), into out; NULL if it is not one. */
static const char *json_string(const char *p, char *out, size_t cap)
{
    size_t n = 0;
    if (*(p = skip_ws(p)) != '"')
        return NULL;
    for (p++; *p && *p != '"'; p++) {
        if (*p == '\\' || n + 1 >= cap)
            return NULL;
        out[n++] = *p;
    }
    out[n] = 0;
    return *p == '"' ? p + 1 : NULL;
}

static const char *json_uint(const char *p, uint64_t *v)
{
    char *end;
    p = skip_ws(p);
    if (*p < '0' || *p > '9')
        return NULL;
    errno = 0;
    *v = strtoull(p, &end, 10);
    return errno ? NULL : end;
}

/* The stamps held in the file: 0 (none kept, or kept for another key: d left empty), or -1 with
 * why in err. */
static int stamps_load(const stamps_t *st, stamps_data *d, char *err, int err_len)
{
    static char text[16384];
    char key[64] = "", name[64];
    const char *p, *why = NULL;
    int have_own = 0, have_streams = 0;
    FILE *fh = fopen(st->path, "rb");
    size_t n;
    memset(d, 0, sizeof *d);
    if (!fh) {
        if (errno == ENOENT)
            return 0;
        snprintf(err, (size_t)err_len, "cannot read signing timestamps %s: %s", st->path,
                 strerror(errno));
        return -1;
    }
    n = fread(text, 1, sizeof text - 1, fh);
    fclose(fh);
    text[n] = 0;
    p = skip_ws(text);
    if (*p++ != '{') {
        why = "not a JSON object";
        goto bad;
    }
    for (;;) {
        if (!(p = json_string(p, name, sizeof name)) || *(p = skip_ws(p)) != ':') {
            why = "not the keys of SigningStamps";
            goto bad;
        }
        p++;
        if (strcmp(name, "key") == 0) {
            p = json_string(p, key, sizeof key);
        } else if (strcmp(name, "timestamp") == 0) {
            p = json_uint(p, &d->own);
            have_own = p != NULL;
        } else if (strcmp(name, "streams") == 0) {
            if (*(p = skip_ws(p)) != '{') {
                why = "streams is not an object";
                goto bad;
            }
            p = skip_ws(p + 1);
            while (p && *p != '}') {
                char ids[64];
                unsigned a, b, c;
                char extra;
                if (d->n >= MAX_STREAMS || !(p = json_string(p, ids, sizeof ids)) ||
                    sscanf(ids, "%u,%u,%u%c", &a, &b, &c, &extra) != 3 || a > 255 || b > 255 ||
                    c > 255 || *(p = skip_ws(p)) != ':' || !(p = json_uint(p + 1, &d->stamps[d->n]))) {
                    why = "a stream is not link,system,component: timestamp";
                    goto bad;
                }
                d->ids[d->n][0] = (uint8_t)a;
                d->ids[d->n][1] = (uint8_t)b;
                d->ids[d->n][2] = (uint8_t)c;
                d->n++;
                p = skip_ws(p);
                if (*p == ',')
                    p = skip_ws(p + 1);
            }
            have_streams = p != NULL;
            if (p)
                p++;
        } else {
            p = NULL;
        }
        if (!p) {
            why = "a value is not what SigningStamps writes";
            goto bad;
        }
        p = skip_ws(p);
        if (*p == ',') {
            p++;
            continue;
        }
        if (*p == '}')
            break;
        why = "not a JSON object";
        goto bad;
    }
    if (strcmp(key, st->key_id) != 0) { /* kept for another key: a new key starts afresh */
        memset(d, 0, sizeof *d);
        return 0;
    }
    if (!have_own || !have_streams) {
        why = have_own ? "no streams" : "no timestamp";
        goto bad;
    }
    return 0;
bad:
    snprintf(err, (size_t)err_len, "signing timestamps %s are unreadable (%s); delete the file "
             "to start afresh (and accept, for a minute, recordings of an earlier session)",
             st->path, why);
    return -1;
}

/* Write the timestamps now held, merged with the file's (another session with the same key may
 * have moved them on), through a temporary file renamed into place; 0, or -1 with st->error. */
static int stamps_save(stamps_t *st, const fw_endpoint *ep)
{
    static stamps_data d;
    char tmp[4300];
    uint8_t ids[3];
    uint64_t stamp, own = fw_endpoint_signing_timestamp(ep);
    FILE *fh;
    st->saved_at = monotonic();
    if (stamps_load(st, &d, st->error, sizeof st->error) != 0)
        return -1;
    for (int i = 0; fw_endpoint_signing_stream(ep, i, ids, &stamp); i++) {
        int j = 0;
        while (j < d.n && memcmp(d.ids[j], ids, 3) != 0)
            j++;
        if (j == d.n) {
            if (d.n >= MAX_STREAMS)
                continue;
            memcpy(d.ids[d.n], ids, 3);
            d.stamps[d.n++] = stamp;
        } else if (stamp > d.stamps[j]) {
            d.stamps[j] = stamp;
        }
    }
    /* sorted by stream, as json.dumps(sorted(...)) writes them */
    for (int i = 1; i < d.n; i++)
        for (int j = i; j > 0 && memcmp(d.ids[j - 1], d.ids[j], 3) > 0; j--) {
            uint8_t t[3];
            uint64_t s = d.stamps[j];
            memcpy(t, d.ids[j], 3);
            memcpy(d.ids[j], d.ids[j - 1], 3);
            memcpy(d.ids[j - 1], t, 3);
            d.stamps[j] = d.stamps[j - 1];
            d.stamps[j - 1] = s;
        }
    snprintf(tmp, sizeof tmp, "%s.%ld.tmp", st->path, (long)getpid());
    fh = fopen(tmp, "w");
    if (fh) {
        fprintf(fh, "{\"key\": \"%s\", \"timestamp\": %llu, \"streams\": {", st->key_id,
                (unsigned long long)(own > d.own ? own : d.own));
        for (int i = 0; i < d.n; i++)
            fprintf(fh, "%s\"%u,%u,%u\": %llu", i ? ", " : "", d.ids[i][0], d.ids[i][1],
                    d.ids[i][2], (unsigned long long)d.stamps[i]);
        fprintf(fh, "}}\n");
    }
    if (!fh || fclose(fh) != 0 || rename(tmp, st->path) != 0) {
        snprintf(st->error, sizeof st->error, "signing timestamps not saved to %s: %s", st->path,
                 strerror(errno));
        unlink(tmp);
        return -1;
    }
    st->error[0] = 0;
    return 0;
}

static uint64_t signing_now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_REALTIME, &ts);
    return ((uint64_t)ts.tv_sec - FW_EPOCH_2015) * 100000ull + (uint64_t)ts.tv_nsec / 10000ull;
}

/* One row of the refused sources: the port's (foreign_address) or the endpoint's. */
typedef struct {
    char source[FW_SOURCE_LEN];
    int has_ids, others;
    unsigned sysid, compid;
    const char *reason;
    unsigned long count;
    uint64_t first_ms;
} source_row;

static void print_row(const source_row *r, int first)
{
    char when[32], ids[48];
    time_t sec = (time_t)(r->first_ms / 1000u);
    struct tm tm;
    if (r->others) {
        fprintf(stderr, "%s{\"source\": \"others\", \"count\": %lu}", first ? "" : ", ",
                r->count);
        return;
    }
    gmtime_r(&sec, &tm);
    strftime(when, sizeof when, "%Y-%m-%dT%H:%M:%S", &tm);
    if (r->has_ids)
        snprintf(ids, sizeof ids, "\"sysid\": %u, \"compid\": %u", r->sysid, r->compid);
    else
        snprintf(ids, sizeof ids, "\"sysid\": null, \"compid\": null");
    fprintf(stderr, "%s{\"source\": \"%s\", %s, \"reason\": \"%s\", \"count\": %lu, \"first\": "
            "\"%s.%03u+00:00\"}", first ? "" : ", ", r->source, ids, r->reason, r->count, when,
            (unsigned)(r->first_ms % 1000u));
}

/* "pil-fw: refused sources " and the JSON list firmware_stub/main.py writes: the port's rows and
 * the endpoint's, most refused first (a stable sort: the Python's order among equals). */
static void print_sources(const port_t *p, const fw_endpoint *ep)
{
    static source_row rows[MAX_SOURCES + FW_MAX_SOURCES + 2];
    int n = 0, n_ep;
    uint32_t ep_others;
    const fw_refused_source *refused = fw_endpoint_refused(ep, &n_ep, &ep_others);
    for (int i = 0; i < p->n_sources; i++, n++) {
        const source_t *s = &p->sources[i];
        memset(&rows[n], 0, sizeof rows[n]);
        snprintf(rows[n].source, sizeof rows[n].source, "%s:%u", inet_ntoa(s->addr.sin_addr),
                 ntohs(s->addr.sin_port));
        rows[n].has_ids = s->has_ids;
        rows[n].sysid = s->sysid;
        rows[n].compid = s->compid;
        rows[n].reason = "foreign_address";
        rows[n].count = s->count;
        rows[n].first_ms = (uint64_t)s->first.tv_sec * 1000u + (uint64_t)s->first.tv_nsec / 1000000u;
    }
    if (p->others) {
        memset(&rows[n], 0, sizeof rows[n]);
        rows[n].others = 1;
        rows[n++].count = p->others;
    }
    for (int i = 0; i < n_ep; i++, n++) {
        memset(&rows[n], 0, sizeof rows[n]);
        memcpy(rows[n].source, refused[i].source, sizeof rows[n].source);
        rows[n].has_ids = refused[i].has_ids;
        rows[n].sysid = refused[i].sysid;
        rows[n].compid = refused[i].compid;
        rows[n].reason = fw_reject_names[refused[i].reason];
        rows[n].count = refused[i].count;
        rows[n].first_ms = refused[i].first_ms;
    }
    if (ep_others) {
        memset(&rows[n], 0, sizeof rows[n]);
        rows[n].others = 1;
        rows[n++].count = ep_others;
    }
    for (int i = 1; i < n; i++) /* insertion sort: stable */
        for (int j = i; j > 0 && rows[j - 1].count < rows[j].count; j--) {
            source_row t = rows[j];
            rows[j] = rows[j - 1];
            rows[j - 1] = t;
        }
    fprintf(stderr, "pil-fw: refused sources [");
    for (int i = 0; i < n; i++)
        print_row(&rows[i], i == 0);
    fprintf(stderr, "]\n");
}

/* Where the bytes just read came from (firmware_stub/main.py's _source), and when. */
static void name_source(fw_endpoint *ep, const port_t *p)
{
    char text[FW_SOURCE_LEN];
    struct timespec ts;
    const struct sockaddr_in *from = p->locked ? &p->peer : p->has_sender ? &p->sender : NULL;
    clock_gettime(CLOCK_REALTIME, &ts);
    if (p->udp && from)
        snprintf(text, sizeof text, "%s:%u", inet_ntoa(from->sin_addr), ntohs(from->sin_port));
    else
        snprintf(text, sizeof text, "%.*s", (int)sizeof text - 1, p->describe);
    fw_endpoint_set_source(ep, text, (uint64_t)ts.tv_sec * 1000u + (uint64_t)ts.tv_nsec / 1000000u);
}

/* How the run ended, for firmware.log (firmware_stub/main.py's finally: the stamps saved, the
 * summary written, the ports closed); returns the exit status. */
static int finish(int status, fw_endpoint *ep, port_t *p, stamps_t *st, gcs_port_t *gcs,
                  int n_gcs)
{
    char line[512];
    if (st && stamps_save(st, ep) != 0)
        fprintf(stderr, "pil-fw: %s\n", st->error);
    print_sources(p, ep);
    fw_endpoint_summary(ep, (uint32_t)p->foreign, line, sizeof line);
    fprintf(stderr, "%s\n", line);
    fflush(stderr);
    if (p->udp && p->conn >= 0)
        close(p->conn);
    close(p->fd);
    for (int i = 0; i < n_gcs; i++)
        close(gcs[i].fd);
    return status;
}

static void usage(void)
{
    static const char *const shipped[] = FW_VEHICLES;
    printf("usage: pil-fw [--link {udp,serial}] [--bind BIND] [--port PORT] [--peer HOST:PORT] "
           "[--device DEVICE] [--baud BAUD] [--controller FCS] [--param-set SET] "
           "[--param NAME=VALUE] [--airframe NAME|FILE] [--rate HZ] [--idle-timeout S] "
           "[--no-internals] [--gcs URL] [--signing-key FILE] [--check-config]\n\n"
           "pil-fw in C: the flags of pil-fw (firmware_stub/main.py), without --behave.\n"
           "  --peer HOST:PORT   UDP: hear only the simulator at this address, from the start\n"
           "                     (without it, the first to say HEARTBEAT is the one heard)\n"
           "  --airframe NAME|FILE  the airframe flown: a vehicle shipped with the bench (");
    for (int i = 0; i < FW_N_VEHICLES; i++)
        printf("%s%s", i ? ", " : "", shipped[i]);
    printf("),\n                     a vehicle file, or a TOML file with an [airframe] table; "
           "default %s\n"
           "  --gcs URL          a ground station's port (udpout:HOST:PORT, udpin:HOST:PORT or\n"
           "                     udp:HOST:PORT): HEARTBEAT and the parameter protocol, PARAM_SET\n"
           "                     until a simulator shakes hands (repeatable, up to %d)\n"
           "  --signing-key FILE MAVLink 2 signing with the key in FILE; the signing timestamps\n"
           "                     are kept beside it (FILE.%d.stamps)\n"
           "  --check-config     read the options and the files (airframe, signing key) as at\n"
           "                     start, print the airframe flown as an [airframe] table and\n"
           "                     exit 0, without opening a port (a refusal: as at start, exit 2)\n",
           FW_DEFAULT_VEHICLE, MAX_GCS, FW_SYSID);
}

int main(int argc, char **argv)
{
    static const char *const links[] = {"udp", "serial", NULL};
    static fw_app_args args;
    static uint8_t buf[65536];
    static char *rest[256];
    static stamps_t stamps;
    static gcs_port_t gcs[MAX_GCS];
    const char *gcs_urls[MAX_GCS], *peer = NULL;
    char err[FW_ERR_LEN], why[FW_ERR_LEN];
    fw_endpoint_config cfg;
    fw_endpoint *ep = fw_endpoint_instance();
    port_t port = {0};
    stamps_t *st = NULL;
    double last_rx, last_hb, told = -1e9;
    int rc, n_rest = 0, n_gcs = 0;
    for (int i = 1; i < argc; i++)
        if (strcmp(argv[i], "-h") == 0 || strcmp(argv[i], "--help") == 0) {
            usage();
            return 0;
        }
    /* the host's own flags (--gcs, --peer: the target has neither); the rest is pil-fw's */
    rest[n_rest++] = argv[0];
    for (int i = 1; i < argc && n_rest < 255; i++) {
        const char *arg = argv[i], *value = NULL;
        int is_gcs = strncmp(arg, "--gcs", 5) == 0 && (!arg[5] || arg[5] == '=');
        int is_peer = strncmp(arg, "--peer", 6) == 0 && (!arg[6] || arg[6] == '=');
        if (!is_gcs && !is_peer) {
            rest[n_rest++] = argv[i];
            continue;
        }
        value = strchr(arg, '=') ? strchr(arg, '=') + 1 : (i + 1 < argc ? argv[++i] : NULL);
        if (!value) {
            fprintf(stderr, "pil-fw: argument %s: expected one argument\n", arg);
            return FW_EXIT_CONFIG;
        }
        if (is_peer) {
            peer = value;
        } else if (n_gcs >= MAX_GCS) {
            fprintf(stderr, "pil-fw: --gcs: pil-fw in C serves at most %d ground-station "
                    "ports\n", MAX_GCS);
            return FW_EXIT_CONFIG;
        } else {
            gcs_urls[n_gcs++] = value;
        }
    }
    if ((rc = fw_app_configure(&args, n_rest, rest, links, read_file, err, sizeof err))) {
        fprintf(stderr, "pil-fw: %s\n", err);
        return rc;
    }
    fw_app_endpoint_config(&args, "c-host", signing_now(), NULL, &cfg);
    fw_endpoint_init(ep, &cfg);
    if (args.has_key) { /* what this autopilot signed and accepted in earlier sessions */
        static stamps_data held;
        st = &stamps;
        snprintf(st->path, sizeof st->path, "%s.%d.stamps", args.signing_key_file, FW_SYSID);
        fw_endpoint_stamps_key_id(args.key, st->key_id);
        if (stamps_load(st, &held, st->error, sizeof st->error) != 0) {
            fprintf(stderr, "pil-fw: %s\n", st->error);
            return FW_EXIT_CONFIG;
        }
        if (fw_endpoint_signing_restore(ep, held.own, held.n, (const uint8_t(*)[3])held.ids,
                                        held.stamps) != 0) {
            fprintf(stderr, "pil-fw: signing timestamps %s hold more streams than pil-fw in C "
                    "keeps\n", st->path);
            return FW_EXIT_CONFIG;
        }
        st->saved_at = -SAVE_PERIOD_S; /* saved at the first heartbeat, as pil-fw */
    }
    if (args.check_config) { /* firmware_stub/main.py's --check-config: no port opened */
        static char text[1024];
        fw_app_airframe_text(&args.airframe, text, sizeof text);
        fputs(text, stdout);
        fflush(stdout);
        return FW_EXIT_OK;
    }
    if (strcmp(args.link, "udp") == 0) {
        rc = 0;
        if (peer && resolve(peer, &port.peer, why, sizeof why) != 0) {
            snprintf(err, sizeof err, "--peer %.240s", why);
            rc = -1;
        }
        port.conn = -1; /* until the peer is known (port_lock) */
        if (!rc)
            rc = udp_open(&port, args.bind, args.port, err, sizeof err);
        if (!rc && peer) { /* nobody else can shake hands */
            port.sender = port.peer;
            port.has_sender = 1;
            port_lock(&port);
        }
    } else if (!args.device) {
        snprintf(err, sizeof err, "--link serial needs --device");
        rc = -1;
    } else {
        rc = serial_open(&port, args.device, args.baud, err, sizeof err);
    }
    for (int i = 0; !rc && i < n_gcs; i++)
        if ((rc = gcs_open(&gcs[i], gcs_urls[i], err, sizeof err)) != 0)
            n_gcs = i;
    if (rc) {
        fprintf(stderr, "pil-fw: %s\n", err);
        return FW_EXIT_CONFIG;
    }
    signal(SIGTERM, on_signal);
    signal(SIGHUP, on_signal);
    signal(SIGINT, on_signal);
    signal(SIGPIPE, SIG_IGN);
    printf("pil-fw: listening on %s\n", port.describe);
    fflush(stdout);
    last_rx = last_hb = monotonic();
    while (!stop) {
        const uint8_t *reply;
        size_t n_reply;
        int partial = fw_endpoint_partial(ep);
        ssize_t n = port_recv(&port, buf, sizeof buf, partial ? QUIET_S : 0.2);
        double now = monotonic();
        if (n < 0) {
            fprintf(stderr, "pil-fw: link failed: %s\n", strerror(errno));
            return finish(FW_EXIT_LINK, ep, &port, st, gcs, n_gcs);
        }
        if (port.has_refused) { /* one it does not hear: say it is locked, once a second */
            if (now - told >= FW_LOCKED_NOTICE_S) {
                n_reply = fw_endpoint_locked_notice(ep, &reply);
                sendto(port.fd, reply, n_reply, 0, (const struct sockaddr *)&port.refused,
                       sizeof port.refused);
                told = now;
            }
            port.has_refused = 0;
        }
        if (partial && n == 0)
            fw_endpoint_line_quiet(ep);
        if (n > 0) {
            last_rx = now;
            name_source(ep, &port);
            n_reply = fw_endpoint_receive(ep, buf, (size_t)n, &reply);
            if (fw_endpoint_has_peer(ep) && port.udp && !port.locked && port.has_sender) {
                port.peer = port.sender; /* from now on only the simulator that shook hands */
                port_lock(&port);
            }
            if (port_send(&port, reply, n_reply)) {
                fprintf(stderr, "pil-fw: link failed: %s\n", strerror(errno));
                return finish(FW_EXIT_LINK, ep, &port, st, gcs, n_gcs);
            }
        }
        for (int i = 0; i < n_gcs; i++)
            gcs_serve(&gcs[i], ep, buf, sizeof buf);
        if (now - last_hb >= FW_HEARTBEAT_PERIOD_S) {
            last_hb = now;
            if (fw_endpoint_has_peer(ep)) {
                n_reply = fw_endpoint_heartbeat(ep, &reply);
                port_send(&port, reply, n_reply);
            }
            if (st && now - st->saved_at >= SAVE_PERIOD_S)
                stamps_save(st, ep); /* a failure is said when stopping */
            for (int i = 0; i < n_gcs; i++) {
                n_reply = fw_endpoint_gcs_heartbeat(ep, &reply);
                gcs_send(&gcs[i], reply, n_reply);
            }
        }
        if (args.idle_timeout > 0 && fw_endpoint_has_peer(ep) && now - last_rx > args.idle_timeout) {
            fprintf(stderr, "pil-fw: simulator silent for %g s, exiting\n",
                    (double)args.idle_timeout);
            return finish(FW_EXIT_IDLE, ep, &port, st, gcs, n_gcs);
        }
    }
    return finish(FW_EXIT_OK, ep, &port, st, gcs, n_gcs);
}
