/* Cortex-M4F start-up for the STM32F405: vector table, .data/.bss set-up, FPU on, main. */
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "semihost.h"

extern uint32_t _estack, _sidata, _sdata, _edata, _sbss, _ebss;
int main(void);
void fw_reset(void);
void fw_usart1_irq(void);

#define SCB_CPACR (*(volatile uint32_t *)0xE000ED88)

#define SCB_CFSR (*(volatile uint32_t *)0xE000ED28)

/* The exception frame's stacked PC and the fault status, for firmware.log. */
void fw_fault_report(const uint32_t *frame)
{
    char text[80];
    int err = sh_open(":tt", SH_MODE_APPEND);
    snprintf(text, sizeof text, "pil-fw: hard fault at pc 0x%08lx (CFSR 0x%08lx)\n",
             (unsigned long)frame[6], (unsigned long)SCB_CFSR);
    sh_write(err, text, (int)strlen(text));
    sh_exit(5);
}

__attribute__((naked)) static void fault(void)
{
    __asm__ volatile("tst lr, #4\n ite eq\n mrseq r0, msp\n mrsne r0, psp\n b fw_fault_report");
}

static void idle_irq(void) {}

/* 16 system exceptions, then the STM32F405's interrupts up to USART1 (IRQ 37) */
__attribute__((section(".isr_vector"), used)) static void (*const vectors[16 + 38])(void) = {
    [0] = (void (*)(void))&_estack,
    [1] = fw_reset,
    [2] = fault, [3] = fault, [4] = fault, [5] = fault, [6] = fault,
    [11] = idle_irq, [12] = idle_irq, [14] = idle_irq,
    [15] = idle_irq,              /* SysTick: wakes a waiting main loop, nothing more */
    [16 + 37] = fw_usart1_irq,
};

void fw_reset(void)
{
    memcpy(&_sdata, &_sidata, (size_t)((char *)&_edata - (char *)&_sdata));
    memset(&_sbss, 0, (size_t)((char *)&_ebss - (char *)&_sbss));
    SCB_CPACR |= 0xFu << 20; /* CP10 and CP11: the FPU, full access */
    __asm__ volatile("dsb\n isb" ::: "memory");
    sh_exit(main());
}
