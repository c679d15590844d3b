/* A QEMU TCG plugin that counts the guest instructions a program executes, for the aarch64
 * instruction budgets (scripts/insns-aarch64.sh). Debian 12's qemu-user is built with plugin
 * support but ships no plugins, and no package has qemu-plugin.h, so the few entry points used
 * are declared here (plugin API version 1, QEMU 7.2).
 *
 * The count is one inline add per executed translation block. The adds of concurrent guest
 * threads are not atomic, so only single-threaded programs are counted exactly.
 *
 *   gcc -O2 -shared -fPIC -o qemu-insn-count.so scripts/qemu-insn-count.c
 *   qemu-aarch64 -L SYSROOT -plugin ./qemu-insn-count.so -d plugin PROGRAM ARGS...
 * prints "qemu-insn-count: N instructions" on stderr when the program exits. */
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>

typedef uint64_t qemu_plugin_id_t;
typedef struct qemu_info_t qemu_info_t;
struct qemu_plugin_tb;
enum qemu_plugin_op { QEMU_PLUGIN_INLINE_ADD_U64 };
typedef void (*qemu_plugin_vcpu_tb_trans_cb_t)(qemu_plugin_id_t id, struct qemu_plugin_tb* tb);
typedef void (*qemu_plugin_udata_cb_t)(qemu_plugin_id_t id, void* userdata);

void qemu_plugin_register_vcpu_tb_trans_cb(qemu_plugin_id_t id, qemu_plugin_vcpu_tb_trans_cb_t cb);
size_t qemu_plugin_tb_n_insns(const struct qemu_plugin_tb* tb);
void qemu_plugin_register_vcpu_tb_exec_inline(struct qemu_plugin_tb* tb, enum qemu_plugin_op op, void* ptr,
                                              uint64_t imm);
void qemu_plugin_register_atexit_cb(qemu_plugin_id_t id, qemu_plugin_udata_cb_t cb, void* userdata);
void qemu_plugin_outs(const char* string);

#define EXPORT __attribute__((visibility("default")))

EXPORT int qemu_plugin_version = 1;

static uint64_t executed;

/* Called once per block when QEMU translates it; the inline add then runs on every execution. */
static void onTranslate(qemu_plugin_id_t id, struct qemu_plugin_tb* tb) {
  (void)id;
  qemu_plugin_register_vcpu_tb_exec_inline(tb, QEMU_PLUGIN_INLINE_ADD_U64, &executed, qemu_plugin_tb_n_insns(tb));
}

static void onExit(qemu_plugin_id_t id, void* userdata) {
  (void)id;
  (void)userdata;
  char line[80];
  snprintf(line, sizeof line, "qemu-insn-count: %llu instructions\n", (unsigned long long)executed);
  qemu_plugin_outs(line);
}

EXPORT int qemu_plugin_install(qemu_plugin_id_t id, const qemu_info_t* info, int argc, char** argv) {
  (void)info;
  (void)argc;
  (void)argv;
  qemu_plugin_register_vcpu_tb_trans_cb(id, onTranslate);
  qemu_plugin_register_atexit_cb(id, onExit, NULL);
  return 0;
}
