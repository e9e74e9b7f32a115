/* FMI 2.0 callbacks that need C: the logger is variadic (printf-style), which stable Rust cannot
 * define. The message is formatted here and the finished string handed to a Rust function.
 *
 * The format comes from the FMU and is not trusted: a C variadic function cannot know how many
 * arguments it was given, so vsnprintf on "%s%s%n" with no arguments dereferences and writes
 * through whatever the registers and stack hold, and crashes the master. Instead the format is
 * walked here one conversion at a time, each formatted by snprintf with a specification rebuilt
 * from parsed, whitelisted parts and one argument of the type it names:
 *  - %n (a write through an argument) and anything not whitelisted (positional %1$d, %ls, %m,
 *    unknown letters) make the whole message the raw format text, nothing expanded;
 *  - %s reads its string through process_vm_readv on this process, which fails with EFAULT on
 *    an unmapped address instead of faulting, and reads at most the bound below (or the
 *    precision): a missing argument gives garbage text or "(unreadable)", never a crash;
 *  - numbers and %p read a missing argument as garbage bits, which is harmless;
 *  - widths and precisions are clamped to the bound, the message to COSIM_LOG_MAX bytes. */
#define _GNU_SOURCE
#include <errno.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/uio.h>
#include <unistd.h>

/* Longest message handed on, in bytes (longer ones are cut and flagged). */
#define COSIM_LOG_MAX 4096

/* Flags passed with a message. */
#define COSIM_LOG_TRUNCATED 1
#define COSIM_LOG_UNFORMATTED 2

/* Implemented in Rust (src/fmi.rs). */
extern void cosim_log_forward(void *env, const char *instance, int status, const char *category,
                              const char *message, int flags);

/* Copies up to cap - 1 bytes of the string at p into dst (NUL-terminated), page by page, without
 * ever faulting. Returns 0, or -1 if the first byte is unreadable; a string that becomes
 * unreadable later is cut there. */
static int copy_untrusted(const char *p, char *dst, size_t cap) {
    static long page = 0;
    size_t off = 0;
    dst[0] = '\0';
    if (p == NULL) return -1;
    if (page <= 0) {
        page = sysconf(_SC_PAGESIZE);
        if (page <= 0) page = 4096;
    }
    while (off + 1 < cap) {
        uintptr_t at = (uintptr_t)p + off;
        size_t n = (size_t)page - (size_t)(at % (uintptr_t)page);
        if (n > cap - 1 - off) n = cap - 1 - off;
        struct iovec local = {dst + off, n};
        struct iovec remote = {(void *)at, n};
        ssize_t got = process_vm_readv(getpid(), &local, 1, &remote, 1, 0);
        if (got <= 0) {
            if (got < 0 && errno != EFAULT) {
                /* No process_vm_readv (seccomp, old kernel): probe with write(2) to a pipe,
                 * which also fails with EFAULT instead of faulting. */
                int fds[2];
                if (pipe(fds) != 0) break;
                got = write(fds[1], (const void *)at, n);
                if (got > 0) got = read(fds[0], dst + off, (size_t)got);
                close(fds[0]);
                close(fds[1]);
                if (got <= 0) break;
            } else {
                break;
            }
        }
        void *nul = memchr(dst + off, '\0', (size_t)got);
        if (nul != NULL) return 0;
        off += (size_t)got;
        dst[off] = '\0';
    }
    if (off == 0) return -1;
    dst[off] = '\0';
    return 0;
}

/* Output buffer: appends up to COSIM_LOG_MAX bytes and remembers whether more was cut. */
typedef struct {
    char text[COSIM_LOG_MAX + 1];
    size_t len;
    int truncated;
} Out;

static void put(Out *o, const char *s, size_t n) {
    size_t room = COSIM_LOG_MAX - o->len;
    if (n > room) {
        n = room;
        o->truncated = 1;
    }
    memcpy(o->text + o->len, s, n);
    o->len += n;
    o->text[o->len] = '\0';
}

static int clamp(long v) {
    if (v > COSIM_LOG_MAX) return COSIM_LOG_MAX;
    if (v < -COSIM_LOG_MAX) return -COSIM_LOG_MAX;
    return (int)v;
}

/* Formats `fmt` with `args` into o; returns 0, or -1 on a conversion that is not whitelisted
 * (o then holds a partial text the caller discards). */
static int format_checked(Out *o, const char *fmt, va_list args) {
    /* A formatted number is at most a few hundred bytes beyond its clamped width/precision. */
    static __thread char piece[2 * COSIM_LOG_MAX + 512];
    static __thread char str[COSIM_LOG_MAX + 2];
    const char *p = fmt;
    while (*p != '\0') {
        if (*p != '%') {
            const char *q = strchr(p, '%');
            size_t n = q ? (size_t)(q - p) : strlen(p);
            put(o, p, n);
            p += n;
            continue;
        }
        p++;
        if (*p == '%') {
            put(o, "%", 1);
            p++;
            continue;
        }
        char spec[64];
        size_t k = 0;
        spec[k++] = '%';
        while (*p != '\0' && strchr("-+ #0'", *p) != NULL) {
            if (k < 16) spec[k++] = *p;
            p++;
        }
        int has_width = 0, width = 0, has_prec = 0, prec = 0;
        if (*p == '*') {
            has_width = 1;
            width = clamp(va_arg(args, int));
            p++;
        } else if (*p >= '1' && *p <= '9') {
            long w = 0;
            while (*p >= '0' && *p <= '9') {
                if (w <= COSIM_LOG_MAX) w = w * 10 + (*p - '0');
                p++;
            }
            if (*p == '$') return -1; /* positional arguments */
            has_width = 1;
            width = clamp(w);
        }
        if (*p == '.') {
            p++;
            has_prec = 1;
            if (*p == '*') {
                prec = clamp(va_arg(args, int));
                p++;
                if (prec < 0) has_prec = 0; /* as printf: a negative precision is none */
            } else {
                long v = 0;
                while (*p >= '0' && *p <= '9') {
                    if (v <= COSIM_LOG_MAX) v = v * 10 + (*p - '0');
                    p++;
                }
                prec = clamp(v);
            }
        }
        if (has_width) k += (size_t)snprintf(spec + k, sizeof spec - k, "%d", width);
        if (has_prec) k += (size_t)snprintf(spec + k, sizeof spec - k, ".%d", prec);
        /* Length modifier: 0 none, 'H' hh, 'h', 'l', 'q' ll, 'L', 'j', 'z', 't'. */
        char len = 0;
        const char *lm = p;
        if (p[0] == 'h' && p[1] == 'h') { len = 'H'; p += 2; }
        else if (p[0] == 'l' && p[1] == 'l') { len = 'q'; p += 2; }
        else if (*p != '\0' && strchr("hlLjzt", *p) != NULL) { len = *p; p++; }
        memcpy(spec + k, lm, (size_t)(p - lm));
        k += (size_t)(p - lm);
        char conv = *p;
        if (conv == '\0') return -1;
        p++;
        spec[k++] = conv;
        spec[k] = '\0';
        int n = -1;
        switch (conv) {
        case 'd': case 'i':
            switch (len) {
            case 0: case 'H': case 'h': n = snprintf(piece, sizeof piece, spec, va_arg(args, int)); break;
            case 'l': n = snprintf(piece, sizeof piece, spec, va_arg(args, long)); break;
            case 'q': n = snprintf(piece, sizeof piece, spec, va_arg(args, long long)); break;
            case 'j': n = snprintf(piece, sizeof piece, spec, va_arg(args, intmax_t)); break;
            case 'z': n = snprintf(piece, sizeof piece, spec, va_arg(args, ptrdiff_t)); break;
            case 't': n = snprintf(piece, sizeof piece, spec, va_arg(args, ptrdiff_t)); break;
            default: return -1;
            }
            break;
        case 'u': case 'o': case 'x': case 'X':
            switch (len) {
            case 0: case 'H': case 'h': n = snprintf(piece, sizeof piece, spec, va_arg(args, unsigned)); break;
            case 'l': n = snprintf(piece, sizeof piece, spec, va_arg(args, unsigned long)); break;
            case 'q': n = snprintf(piece, sizeof piece, spec, va_arg(args, unsigned long long)); break;
            case 'j': n = snprintf(piece, sizeof piece, spec, va_arg(args, uintmax_t)); break;
            case 'z': n = snprintf(piece, sizeof piece, spec, va_arg(args, size_t)); break;
            case 't': n = snprintf(piece, sizeof piece, spec, va_arg(args, size_t)); break;
            default: return -1;
            }
            break;
        case 'e': case 'E': case 'f': case 'F': case 'g': case 'G': case 'a': case 'A':
            if (len == 0 || len == 'l') n = snprintf(piece, sizeof piece, spec, va_arg(args, double));
            else if (len == 'L') n = snprintf(piece, sizeof piece, spec, va_arg(args, long double));
            else return -1;
            break;
        case 'c':
            if (len != 0) return -1; /* %lc needs the locale's wide conversion */
            n = snprintf(piece, sizeof piece, spec, va_arg(args, int));
            break;
        case 'p':
            if (len != 0) return -1;
            n = snprintf(piece, sizeof piece, spec, va_arg(args, void *));
            break;
        case 's': {
            if (len != 0) return -1; /* %ls: wide strings are not read */
            const char *s = va_arg(args, const char *);
            size_t cap = has_prec ? (size_t)prec + 1 : sizeof str;
            if (cap > sizeof str) cap = sizeof str;
            if (copy_untrusted(s, str, cap) != 0) snprintf(str, sizeof str, "%s", s == NULL ? "(null)" : "(unreadable)");
            n = snprintf(piece, sizeof piece, spec, str);
            break;
        }
        default:
            return -1; /* %n and everything not listed above */
        }
        if (n < 0) return -1;
        put(o, piece, (size_t)n < sizeof piece ? (size_t)n : sizeof piece - 1);
    }
    return 0;
}

void cosim_logger(void *env, const char *instance, int status, const char *category,
                  const char *message, ...) {
    /* Per thread: FMUs stepping in parallel threads log at the same time. */
    static __thread Out out;
    char inst[256], cat[256];
    if (copy_untrusted(instance, inst, sizeof inst) != 0) inst[0] = '\0';
    if (copy_untrusted(category, cat, sizeof cat) != 0) cat[0] = '\0';
    out.len = 0;
    out.truncated = 0;
    out.text[0] = '\0';
    int flags = 0;
    if (message != NULL) {
        va_list args;
        va_start(args, message);
        int r = format_checked(&out, message, args);
        va_end(args);
        if (r != 0) {
            out.len = 0;
            out.truncated = 0;
            out.text[0] = '\0';
            static __thread char raw[COSIM_LOG_MAX + 2];
            copy_untrusted(message, raw, sizeof raw);
            put(&out, raw, strlen(raw));
            flags |= COSIM_LOG_UNFORMATTED;
        }
    }
    if (out.truncated) flags |= COSIM_LOG_TRUNCATED;
    cosim_log_forward(env, inst, status, cat, out.text, flags);
}

void *cosim_allocate(size_t n, size_t size) { return calloc(n, size); }

void cosim_free(void *p) { free(p); }
