/* ARM semihosting (QEMU -semihosting-config enable=on,target=native): the command line, files on
 * the host, its clock, and the exit status. With target=native the ":tt" handles are QEMU's own
 * stdin, stdout and stderr. */
#ifndef SEMIHOST_H
#define SEMIHOST_H

#include <stdint.h>

int sh_open(const char *path, int mode);           /* handle, or -1 */
int sh_read(int fd, void *buf, int len);            /* bytes read (0: end of file), or -1 */
int sh_write(int fd, const void *buf, int len);     /* 0 when all were written */
int sh_close(int fd);
int sh_cmdline(char *buf, int len);                 /* 0 on success */
uint32_t sh_clock_cs(void);                         /* host time since start, centiseconds */
uint32_t sh_time(void);                             /* host wall clock, s since 1970 */
int sh_errno(void);
void sh_exit(int code) __attribute__((noreturn));

#define SH_MODE_READ 0    /* "r" */
#define SH_MODE_READ_BIN 1
#define SH_MODE_WRITE 4   /* "w" */
#define SH_MODE_APPEND 8  /* "a" */

#endif
