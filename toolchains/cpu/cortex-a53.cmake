# Cortex-A53 (Raspberry Pi 3, many flight-controller companions): in-order, NEON, crc.
set(FLYVO_CPU_FLAGS -mcpu=cortex-a53)
