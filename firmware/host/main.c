/* pil-fw in C for the host: the same flags, banner, exit codes and one-line errors as
 * firmware_stub/main.py, over a UDP socket or a serial device (a pty in tests). */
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

#define QUIET_S 0.01   /* a frame still half-read after this long without a byte is dropped */
#define SPIN_S 0.0005  /* poll this long before sleeping in select (mavhil/ports.py) */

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

/* mavhil/ports.py's wait_readable: a short poll, then select(). */
static int wait_readable(int fd, double timeout)
{
    fd_set set;
    struct timeval tv = {0, 0};
    double end = monotonic() + (timeout < SPIN_S ? timeout : SPIN_S), rest;
    for (;;) {
        FD_ZERO(&set);
        FD_SET(fd, &set);
        if (select(fd + 1, &set, NULL, NULL, &tv) > 0)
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
    return select(fd + 1, &set, NULL, NULL, &tv) > 0;
}

typedef struct {
    int fd, udp, locked, has_sender;
    struct sockaddr_in peer, sender;
    unsigned long foreign;
    char describe[300];
} port_t;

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

/* Bytes that arrived within timeout: on UDP before the handshake one sender's datagram at a
 * time, after it every datagram of the peer (others counted in foreign). -1: the link failed. */
static ssize_t port_recv(port_t *p, uint8_t *buf, size_t cap, double timeout)
{
    ssize_t total = 0;
    if (!wait_readable(p->fd, timeout))
        return 0;
    if (!p->udp) {
        ssize_t n = read(p->fd, buf, cap);
        return n < 0 && (errno == EAGAIN || errno == EINTR) ? 0 : n;
    }
    while ((size_t)total < cap) {
        struct sockaddr_in from;
        socklen_t len = sizeof from;
        ssize_t n = recvfrom(p->fd, buf + total, cap - (size_t)total, 0,
                             (struct sockaddr *)&from, &len);
        if (n < 0)
            break;
        if (!p->locked) {
            p->sender = from;
            p->has_sender = 1;
            return n;
        }
        if (from.sin_addr.s_addr != p->peer.sin_addr.s_addr || from.sin_port != p->peer.sin_port) {
            p->foreign++;
            continue;
        }
        total += n;
    }
    return total;
}

static int port_send(port_t *p, const uint8_t *data, size_t n)
{
    if (!n)
        return 0;
    if (p->udp) {
        const struct sockaddr_in *to = p->locked ? &p->peer : p->has_sender ? &p->sender : NULL;
        if (to) /* an unreachable simulator is gone: its silence ends the run */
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

static uint64_t signing_now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_REALTIME, &ts);
    return ((uint64_t)ts.tv_sec - FW_EPOCH_2015) * 100000ull + (uint64_t)ts.tv_nsec / 10000ull;
}

static void summary(fw_endpoint *ep, port_t *p)
{
    char line[512];
    fw_endpoint_summary(ep, (uint32_t)p->foreign, line, sizeof line);
    fprintf(stderr, "%s\n", line);
    fflush(stderr);
}

int main(int argc, char **argv)
{
    static const char *const links[] = {"udp", "serial", NULL};
    static fw_app_args args;
    static uint8_t buf[65536];
    char err[FW_ERR_LEN];
    fw_endpoint_config cfg;
    fw_endpoint *ep = fw_endpoint_instance();
    port_t port = {0};
    double last_rx, last_hb;
    int rc;
    for (int i = 1; i < argc; i++)
        if (strcmp(argv[i], "-h") == 0 || strcmp(argv[i], "--help") == 0) {
            printf("usage: pil-fw [--link {udp,serial}] [--bind BIND] [--port PORT] "
                   "[--device DEVICE] [--baud BAUD] [--controller FCS] [--param-set SET] "
                   "[--param NAME=VALUE] --airframe FILE [--rate HZ] [--idle-timeout S] "
                   "[--no-internals] [--signing-key FILE]\n");
            return 0;
        }
    if ((rc = fw_app_configure(&args, argc, argv, links, read_file, err, sizeof err))) {
        fprintf(stderr, "pil-fw: %s\n", err);
        return rc;
    }
    fw_app_endpoint_config(&args, "c-host", signing_now(), NULL, &cfg);
    fw_endpoint_init(ep, &cfg);
    if (strcmp(args.link, "udp") == 0) {
        rc = udp_open(&port, args.bind, args.port, err, sizeof err);
    } else if (!args.device) {
        snprintf(err, sizeof err, "--link serial needs --device");
        rc = -1;
    } else {
        rc = serial_open(&port, args.device, args.baud, err, sizeof err);
    }
    if (rc) {
        fprintf(stderr, "pil-fw: %s\n", err);
        return FW_EXIT_CONFIG;
    }
    signal(SIGTERM, on_signal);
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
            summary(ep, &port);
            return FW_EXIT_LINK;
        }
        if (partial && n == 0)
            fw_endpoint_line_quiet(ep);
        if (n > 0) {
            last_rx = now;
            n_reply = fw_endpoint_receive(ep, buf, (size_t)n, &reply);
            if (fw_endpoint_has_peer(ep) && port.udp && !port.locked && port.has_sender) {
                port.peer = port.sender; /* from now on only the simulator that shook hands */
                port.locked = 1;
            }
            if (port_send(&port, reply, n_reply)) {
                fprintf(stderr, "pil-fw: link failed: %s\n", strerror(errno));
                summary(ep, &port);
                return FW_EXIT_LINK;
            }
        }
        if (now - last_hb >= 1.0) {
            last_hb = now;
            if (fw_endpoint_has_peer(ep)) {
                n_reply = fw_endpoint_heartbeat(ep, &reply);
                port_send(&port, reply, n_reply);
            }
        }
        if (args.idle_timeout > 0 && fw_endpoint_has_peer(ep) && now - last_rx > args.idle_timeout) {
            fprintf(stderr, "pil-fw: simulator silent for %g s, exiting\n",
                    (double)args.idle_timeout);
            summary(ep, &port);
            return FW_EXIT_IDLE;
        }
    }
    summary(ep, &port);
    close(port.fd);
    return FW_EXIT_OK;
}
