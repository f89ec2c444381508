/* FMI 2.0's logger callback is C-variadic (printf-style), which stable
 * Rust cannot define. This one formats the message and hands it to a
 * sink the unit host set (a plain function). */
#include <stdarg.h>
#include <stdio.h>

typedef void (*hev_log_sink)(void *env, const char *instance, int status,
                             const char *category, const char *message);

static hev_log_sink hev_sink = 0;

void hev_fmi2_set_log_sink(hev_log_sink sink) { hev_sink = sink; }

void hev_fmi2_logger(void *env, const char *instance, int status,
                     const char *category, const char *message, ...) {
    char text[2048];
    va_list ap;
    if (!message) {
        message = "";
    }
    va_start(ap, message);
    vsnprintf(text, sizeof text, message, ap);
    va_end(ap);
    if (hev_sink) {
        hev_sink(env, instance, status, category, text);
    }
}
