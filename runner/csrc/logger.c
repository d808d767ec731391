/*
 * The FMI 2.0 logger callback (fmi2CallbackLogger, FMI 2.0 section 2.1.5) is C-variadic: the FMU
 * passes a printf-style format and its arguments. Stable Rust cannot define a variadic function, so
 * this shim formats the message with vsnprintf (measuring first, so messages of any length survive)
 * and hands the finished string to a Rust sink.
 *
 * The component environment the runner passes to fmi2Instantiate points at a structure whose first
 * member is the sink's address; the shim reads only that member and passes the environment back, so
 * this file has no link-time dependency on Rust symbols.
 */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef void (*runner_log_sink)(void *env, const char *instance_name, int status,
                                const char *category, const char *message);

typedef struct {
    runner_log_sink sink;
} runner_log_env;

static void deliver(void *env, const char *instance_name, int status, const char *category,
                    const char *message) {
    runner_log_env *e = (runner_log_env *)env;
    if (e != NULL && e->sink != NULL) {
        e->sink(env, instance_name, status, category, message);
    } else {
        /* No environment (an FMU that does not pass back what it was given): print, lose nothing. */
        fprintf(stderr, "[%s] status %d %s: %s\n", instance_name ? instance_name : "?", status,
                category ? category : "", message ? message : "");
    }
}

void runner_fmi2_logger(void *env, const char *instance_name, int status, const char *category,
                        const char *message, ...) {
    if (message == NULL) {
        deliver(env, instance_name, status, category, "");
        return;
    }
    char small[512];
    va_list args;
    va_list again;
    va_start(args, message);
    va_copy(again, args);
    int needed = vsnprintf(small, sizeof small, message, args);
    va_end(args);
    if (needed < 0) {
        /* An encoding error in the format: deliver the format itself rather than nothing. */
        va_end(again);
        deliver(env, instance_name, status, category, message);
        return;
    }
    if ((size_t)needed < sizeof small) {
        va_end(again);
        deliver(env, instance_name, status, category, small);
        return;
    }
    size_t size = (size_t)needed + 1;
    char *big = (char *)malloc(size);
    if (big == NULL) {
        va_end(again);
        /* Out of memory: the truncated text is better than nothing. */
        deliver(env, instance_name, status, category, small);
        return;
    }
    vsnprintf(big, size, message, again);
    va_end(again);
    deliver(env, instance_name, status, category, big);
    free(big);
}
