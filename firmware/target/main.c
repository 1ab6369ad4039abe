/* pil-fw on the Cortex-M4F (QEMU netduinoplus2). Its command line (the same flags as the host's)
 * comes by semihosting, as do the airframe and key files, the host clock and the exit status.
 * The link is either the fast block channel, semihosting reads and writes on QEMU's stdin and
 * stdout (--link semihosting, the default), or USART1 (--link usart), the one a Pixhawk's
 * TELEM port would be. Diagnostics go to QEMU's stderr. Per step, SysTick measures the
 * instructions (under QEMU's -icount, not cycles) spent parsing, in the control law and packing,
 * and the endpoint reports them (DEBUG_FLOAT_ARRAY "fw_budget", docs/link.md). */
#include <stdio.h>
#include <string.h>

#include "fw_app.h"
#include "semihost.h"

#define SYST_CSR (*(volatile uint32_t *)0xE000E010)
#define SYST_RVR (*(volatile uint32_t *)0xE000E014)
#define SYST_CVR (*(volatile uint32_t *)0xE000E018)
#define NVIC_ISER1 (*(volatile uint32_t *)0xE000E104)
#define RCC_APB2ENR (*(volatile uint32_t *)0x40023844)
#define USART1_SR (*(volatile uint32_t *)0x40011000)
#define USART1_DR (*(volatile uint32_t *)0x40011004)
#define USART1_BRR (*(volatile uint32_t *)0x40011008)
#define USART1_CR1 (*(volatile uint32_t *)0x4001100C)
#define SR_RXNE (1u << 5)
#define SR_TXE (1u << 7)
#define COUNTER_MASK 0xFFFFFFu /* SysTick is 24 bits */
#define PCLK2_HZ 16000000u     /* HSI after reset: no PLL is set up (QEMU does not model one) */
#define CALIBRATION_LOOPS 500000u
/* A frame still half-read after 10 ms of quiet is dropped. SYS_CLOCK is QEMU's virtual clock:
 * it stands still while a semihosting read blocks, and runs while the USART loop sleeps in WFI
 * (-icount with sleep on), which is the only loop that asks it. SYS_TIME is the host's wall
 * clock, in whole seconds: heartbeats and the idle timeout. */
#define QUIET_CS 1

static int fd_in, fd_out, fd_err;

static uint32_t systick_up(void) { return COUNTER_MASK - SYST_CVR; }

static void say(const char *text)
{
    sh_write(fd_err, text, (int)strlen(text));
    sh_write(fd_err, "\n", 1);
}

static int read_file(const char *path, char *buf, int cap, char *err, int err_len)
{
    int fd = sh_open(path, SH_MODE_READ_BIN), n;
    if (fd < 0) {
        snprintf(err, (size_t)err_len, "cannot open it on the host (errno %d)", sh_errno());
        return -1;
    }
    n = sh_read(fd, buf, cap - 1);
    sh_close(fd);
    if (n < 0) {
        snprintf(err, (size_t)err_len, "read failed (errno %d)", sh_errno());
        return -1;
    }
    buf[n] = 0;
    return n;
}

/* SysTick ticks per guest instruction: a loop of two instructions (subs, bne) counted by hand. */
static float calibrate(void)
{
    uint32_t n = CALIBRATION_LOOPS, t0 = systick_up(), dt;
    __asm__ volatile("1: subs %0, %0, #1\n bne 1b" : "+r"(n) : : "cc");
    dt = (systick_up() - t0) & COUNTER_MASK;
    return (float)dt / (2.0f * (float)CALIBRATION_LOOPS);
}

/* ---- USART1: received bytes into a ring by interrupt, sent by polling ---------------------- */
static volatile uint8_t ring[1024];
static volatile uint32_t ring_head, ring_tail;

void fw_usart1_irq(void)
{
    while (USART1_SR & SR_RXNE) {
        uint8_t b = (uint8_t)USART1_DR;
        if (ring_head - ring_tail < sizeof ring)
            ring[ring_head++ % sizeof ring] = b;
    }
}

static void usart_open(long baud)
{
    RCC_APB2ENR |= 1u << 4; /* USART1EN */
    USART1_BRR = (PCLK2_HZ + (uint32_t)baud / 2u) / (uint32_t)baud;
    USART1_CR1 = (1u << 13) | (1u << 5) | (1u << 3) | (1u << 2); /* UE, RXNEIE, TE, RE */
    NVIC_ISER1 = 1u << (37 - 32);
}

/* Waits (WFI) for bytes or the next SysTick wrap; returns what the ring holds. */
static int usart_read(uint8_t *buf, int cap)
{
    int n = 0;
    __asm__ volatile("cpsid i" ::: "memory");
    if (ring_head == ring_tail)
        __asm__ volatile("wfi" ::: "memory");
    __asm__ volatile("cpsie i" ::: "memory");
    while (ring_tail != ring_head && n < cap)
        buf[n++] = ring[ring_tail++ % sizeof ring];
    return n;
}

static void usart_write(const uint8_t *data, size_t n)
{
    for (size_t i = 0; i < n; i++) {
        while (!(USART1_SR & SR_TXE))
            ;
        USART1_DR = data[i];
    }
}

/* ---- the loop ------------------------------------------------------------------------------ */

static int split(char *line, char **argv, int max)
{
    int argc = 0;
    for (char *p = strtok(line, " "); p && argc < max; p = strtok(NULL, " "))
        argv[argc++] = p;
    return argc;
}

int main(void)
{
    static const char *const links[] = {"semihosting", "usart", NULL};
    static char cmdline[2048], err[FW_ERR_LEN], line[FW_ERR_LEN + 64]; /* "pil-fw: " and an error */
    static char *argv[64];
    static fw_app_args args;
    static uint8_t buf[2048];
    static fw_counter counter = {systick_up, COUNTER_MASK, 1.0f};
    fw_endpoint *ep = fw_endpoint_instance();
    fw_endpoint_config cfg;
    int argc, rc, usart;
    uint32_t last_rx, last_rx_s, last_hb_s;

    fd_in = sh_open(":tt", SH_MODE_READ);
    fd_out = sh_open(":tt", SH_MODE_WRITE);
    fd_err = sh_open(":tt", SH_MODE_APPEND);
    if (sh_cmdline(cmdline, sizeof cmdline) != 0) {
        say("pil-fw: no command line (run QEMU with -semihosting-config enable=on,arg=...)");
        return FW_EXIT_CONFIG;
    }
    argc = split(cmdline, argv, 64);
    if ((rc = fw_app_configure(&args, argc, argv, links, read_file, err, sizeof err))) {
        snprintf(line, sizeof line, "pil-fw: %s", err);
        say(line);
        return rc;
    }
    if (args.check_config) { /* the airframe flown, on the host's stdout */
        static char text[1024];
        sh_write(fd_out, text, fw_app_airframe_text(&args.airframe, text, sizeof text));
        return FW_EXIT_OK;
    }
    SYST_RVR = COUNTER_MASK;
    SYST_CVR = 0;
    SYST_CSR = 0x7; /* processor clock, interrupt on wrap (wakes the USART loop), enabled */
    counter.ticks_per_instruction = calibrate();
    fw_app_endpoint_config(&args, "c-qemu", ((uint64_t)sh_time() - FW_EPOCH_2015) * 100000ull,
                           &counter, &cfg);
    fw_endpoint_init(ep, &cfg);
    usart = strcmp(args.link, "usart") == 0;
    if (usart) {
        usart_open(args.baud);
        snprintf(line, sizeof line, "pil-fw: listening on usart1 at %ld baud", args.baud);
    } else {
        snprintf(line, sizeof line, "pil-fw: listening on semihosting");
    }
    say(line);
    snprintf(line, sizeof line, "pil-fw: SysTick counts %.4f ticks per instruction (-icount)",
             (double)counter.ticks_per_instruction);
    say(line);
    last_rx = sh_clock_cs();
    last_rx_s = last_hb_s = sh_time();
    for (;;) {
        const uint8_t *reply;
        size_t n_reply;
        int n;
        uint32_t now, now_s;
        if (usart) {
            n = usart_read(buf, sizeof buf);
        } else {
            n = sh_read(fd_in, buf, sizeof buf); /* blocks until bytes come; 0: the host left */
            if (n <= 0)
                break;
        }
        now = sh_clock_cs();
        now_s = sh_time();
        if (n > 0) {
            last_rx = now;
            last_rx_s = now_s;
            n_reply = fw_endpoint_receive(ep, buf, (size_t)n, &reply);
            if (usart)
                usart_write(reply, n_reply);
            else if (n_reply)
                sh_write(fd_out, reply, (int)n_reply);
        } else if (fw_endpoint_partial(ep) && now - last_rx >= QUIET_CS) {
            fw_endpoint_line_quiet(ep);
        }
        if (now_s != last_hb_s) { /* HEARTBEAT at each second of the host's wall clock */
            last_hb_s = now_s;
            if (fw_endpoint_has_peer(ep)) {
                n_reply = fw_endpoint_heartbeat(ep, &reply);
                if (usart)
                    usart_write(reply, n_reply);
                else
                    sh_write(fd_out, reply, (int)n_reply);
            }
        }
        if (usart && args.idle_timeout > 0 && fw_endpoint_has_peer(ep) &&
            (float)(now_s - last_rx_s) > args.idle_timeout) {
            snprintf(line, sizeof line, "pil-fw: simulator silent for %g s, exiting",
                     (double)args.idle_timeout);
            say(line);
            fw_endpoint_summary(ep, 0, line, sizeof line);
            say(line);
            return FW_EXIT_IDLE;
        }
    }
    fw_endpoint_summary(ep, 0, line, sizeof line);
    say(line);
    return FW_EXIT_OK;
}
