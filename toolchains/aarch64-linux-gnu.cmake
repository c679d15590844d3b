# Cross-compiling flyvo for 64-bit ARM Linux (Cortex-A53/A72/A76 boards) with Debian's
# g++-aarch64-linux-gnu. The target libraries come from a sysroot (FLYVO_SYSROOT, prepared by
# scripts/setup-aarch64.sh) — nothing here names a host path or reads the environment.
set(CMAKE_SYSTEM_NAME Linux)
set(CMAKE_SYSTEM_PROCESSOR aarch64)

set(CMAKE_C_COMPILER aarch64-linux-gnu-gcc)
set(CMAKE_CXX_COMPILER aarch64-linux-gnu-g++)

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
