#include "semihost.h"

#include <string.h>

enum { SYS_OPEN = 0x01, SYS_CLOSE = 0x02, SYS_WRITE = 0x05, SYS_READ = 0x06, SYS_CLOCK = 0x10,
       SYS_TIME = 0x11, SYS_ERRNO = 0x13, SYS_GET_CMDLINE = 0x15, SYS_EXIT_EXTENDED = 0x20 };
#define ADP_STOPPED_APPLICATION_EXIT 0x20026

static int call(int op, void *arg)
{
    register int r0 __asm__("r0") = op;
    register void *r1 __asm__("r1") = arg;
    __asm__ volatile("bkpt 0xab" : "+r"(r0) : "r"(r1) : "memory");
    return r0;
}

int sh_open(const char *path, int mode)
{
    uint32_t a[3] = {(uint32_t)path, (uint32_t)mode, (uint32_t)strlen(path)};
    return call(SYS_OPEN, a);
}

int sh_read(int fd, void *buf, int len)
{
    uint32_t a[3] = {(uint32_t)fd, (uint32_t)buf, (uint32_t)len};
    int left = call(SYS_READ, a);
    return left < 0 || left > len ? -1 : len - left;
}

int sh_write(int fd, const void *buf, int len)
{
    uint32_t a[3] = {(uint32_t)fd, (uint32_t)buf, (uint32_t)len};
    return call(SYS_WRITE, a);
}

int sh_close(int fd)
{
    uint32_t a[1] = {(uint32_t)fd};
    return call(SYS_CLOSE, a);
}

int sh_cmdline(char *buf, int len)
{
    uint32_t a[2] = {(uint32_t)buf, (uint32_t)len};
    return call(SYS_GET_CMDLINE, a);
}

uint32_t sh_clock_cs(void) { return (uint32_t)call(SYS_CLOCK, 0); }
uint32_t sh_time(void) { return (uint32_t)call(SYS_TIME, 0); }
int sh_errno(void) { return call(SYS_ERRNO, 0); }

void sh_exit(int code)
{
    uint32_t a[2] = {ADP_STOPPED_APPLICATION_EXIT, (uint32_t)code};
    for (;;)
        call(SYS_EXIT_EXTENDED, a);
}
