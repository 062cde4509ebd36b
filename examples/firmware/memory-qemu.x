/* QEMU `mps2-an386` (ARM AN386, Cortex-M4F FPGA image): ZBT SSRAM1 at 0x0000_0000 (4 MiB,
   code, boots from its vector table) and ZBT SSRAM2&3 at 0x2000_0000 (4 MiB, data). We use
   only the sizes of the STM32F405 (1 MiB flash, 128 KiB SRAM), so that an image or a stack
   that would not fit the board does not fit here either. */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 1024K
  RAM   : ORIGIN = 0x20000000, LENGTH = 128K
}
