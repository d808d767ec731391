/*
 * Loads and unloads one of our FMU libraries repeatedly (dlopen / fmi2Instantiate /
 * fmi2FreeInstance / dlclose), for valgrind: nothing the library allocates for itself may be left
 * behind by an unload (issue 11; the model-description cache used to leave ~4 KB per unload).
 *
 *   cc -O1 -o /tmp/dlcycle tests/dlcycle.c -ldl
 *   unzip -o -q target/fmus/MassSpringDamper.fmu -d /tmp/msd
 *   valgrind --leak-check=full /tmp/dlcycle /tmp/msd/binaries/linux64/MassSpringDamper.so 5 \
 *       "$(grep -o 'guid="[^"]*"' /tmp/msd/modelDescription.xml | head -1 | cut -d'"' -f2)" 3
 *
 * Arguments: library, load/unload cycles, GUID, instances per cycle. Expected: "definitely
 * lost: 0 bytes in 0 blocks".
 */
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <stdarg.h>
typedef void *(*inst_t)(const char *, int, const char *, const char *, const void *, int, int);
typedef void (*free_t)(void *);
static void logger(void *env, const char *n, int s, const char *c, const char *m, ...) { (void)env;(void)n;(void)s;(void)c;(void)m; }
struct cb { void *logger, *alloc, *freem, *step, *env; };
int main(int argc, char **argv) {
    int cycles = atoi(argv[2]);
    int instances = argc > 4 ? atoi(argv[4]) : 1;
    for (int k = 0; k < cycles; k++) {
        void *h = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
        if (!h) { printf("%s\n", dlerror()); return 1; }
        inst_t inst = (inst_t)dlsym(h, "fmi2Instantiate");
        free_t fr = (free_t)dlsym(h, "fmi2FreeInstance");
        struct cb cb = { (void *)logger, (void *)calloc, (void *)free, NULL, NULL };
        for (int i = 0; i < instances; i++) {
            void *c = inst("m", 1, argv[3], "file:///tmp", &cb, 0, 0);
            if (!c) { printf("instantiate failed\n"); return 1; }
            fr(c);
        }
        dlclose(h);
    }
    return 0;
}
