#!/bin/sh
# Cargo runner for the firmware (see .cargo/config.toml); the ELF is the last argument.
# A `hardware` build (defmt over RTT: it has a `.defmt` section) is flashed and run with
# probe-rs; a `qemu` build runs on the emulated MPS2 AN386 (Cortex-M4F) with semihosting, which
# also carries the exit status. `-icount shift=6,align=off,sleep=off` makes virtual time advance
# 64 ns per executed instruction, deterministically; the firmware reads it back through the
# CMSDK timer (25 MHz) to count instructions.
set -eu
for elf; do :; done
if readelf -S "$elf" 2>/dev/null | grep -q '\.defmt'; then
    exec probe-rs run --chip STM32F405RGTx "$elf"
fi
exec qemu-system-arm -M mps2-an386 -cpu cortex-m4 -nographic \
    -semihosting-config enable=on,target=native \
    -icount shift=6,align=off,sleep=off \
    -kernel "$elf"
