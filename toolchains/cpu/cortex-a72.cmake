# Cortex-A72 (Raspberry Pi 4, RK3399 big cores): out-of-order, NEON, crc.
set(FLYVO_CPU_FLAGS -mcpu=cortex-a72)
