# Cortex-A76 (Raspberry Pi 5, RK3588 big cores): ARMv8.2-A with dot product and fp16.
set(FLYVO_CPU_FLAGS -mcpu=cortex-a76)
