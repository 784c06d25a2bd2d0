/* QEMU mps2-an386 (Cortex-M4): ZBT SSRAM1 holds code at 0x0, SSRAM2/3 are data RAM. */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 4M
  RAM   : ORIGIN = 0x20000000, LENGTH = 4M
}
