/* STM32F405RG (QEMU netduinoplus2): 1 MB flash, 128 KB main SRAM, 64 KB CCM (unused here: it
 * cannot be reached by DMA, and nothing here needs the room). The link fails if the image does
 * not fit; firmware/build.py also checks arm-none-eabi-size against these figures. */
MEMORY
{
    FLASH (rx)  : ORIGIN = 0x08000000, LENGTH = 1024K
    SRAM  (rwx) : ORIGIN = 0x20000000, LENGTH = 128K
    CCM   (rw)  : ORIGIN = 0x10000000, LENGTH = 64K
}

_stack_size = 16K;
_estack = ORIGIN(SRAM) + LENGTH(SRAM);
ENTRY(fw_reset)

SECTIONS
{
    .isr_vector : { KEEP(*(.isr_vector)) } > FLASH
    .text : {
        *(.text*)
        KEEP(*(.init)) KEEP(*(.fini))
        *(.rodata*)
        . = ALIGN(4);
    } > FLASH
    .ARM.exidx : { *(.ARM.exidx*) } > FLASH
    _sidata = LOADADDR(.data);
    .data : {
        . = ALIGN(4);
        _sdata = .;
        *(.data*)
        . = ALIGN(4);
        _edata = .;
    } > SRAM AT > FLASH
    .bss (NOLOAD) : {
        . = ALIGN(4);
        _sbss = .;
        *(.bss*) *(COMMON)
        . = ALIGN(4);
        _ebss = .;
        end = .;  /* newlib's sbrk: no heap is used, the symbol only has to exist */
    } > SRAM
    .stack (NOLOAD) : {
        . = ALIGN(8);
        . = . + _stack_size;
    } > SRAM
    ASSERT(_ebss + _stack_size <= _estack, "pil-fw: RAM overflow: .data + .bss + stack exceed the STM32F405's 128 KB SRAM")
}
