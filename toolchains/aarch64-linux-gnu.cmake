# Cross-compiling flyvo for 64-bit ARM Linux (Cortex-A53/A72/A76 boards) with Debian's
# g++-aarch64-linux-gnu. The target libraries come from a sysroot (FLYVO_SYSROOT, prepared by
# scripts/setup-aarch64.sh) — nothing here names a host path or reads the environment.
set(CMAKE_SYSTEM_NAME Linux)
set(CMAKE_SYSTEM_PROCESSOR aarch64)

set(CMAKE_C_COMPILER aarch64-linux-gnu-gcc)
set(CMAKE_CXX_COMPILER aarch64-linux-gnu-g++)

# No implicit FMA contraction: GCC fuses a*b+c into one fmadd on aarch64 by default (C++ is
# never in the ISO "off" mode), while x86-64 without -mfma cannot, so the same source would
# round differently on the two. With contraction off the ARM build does the same IEEE
# operations as the x86 one, which is what lets CI compare an ARM replay against the x86 replay
# (scripts/test-aarch64.sh). NEON kernels that want a fused multiply-add say so with vfmaq_*.
set(CMAKE_C_FLAGS_INIT "-ffp-contract=off")
set(CMAKE_CXX_FLAGS_INIT "-ffp-contract=off")

set(FLYVO_SYSROOT "" CACHE PATH "Debian arm64 sysroot with flyvo's -dev packages")
if(FLYVO_SYSROOT)
  set(CMAKE_SYSROOT ${FLYVO_SYSROOT})
  set(CMAKE_FIND_ROOT_PATH ${FLYVO_SYSROOT})
endif()
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_PACKAGE ONLY)

# Tests run under user-mode emulation with the sysroot's own loader and libc (a mismatched
# loader makes pthread_create spin forever under qemu).
if(FLYVO_SYSROOT)
  set(CMAKE_CROSSCOMPILING_EMULATOR qemu-aarch64;-L;${FLYVO_SYSROOT})
endif()
