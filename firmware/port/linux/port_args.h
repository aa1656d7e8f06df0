/*
 * port_args.h - the Linux tools' command-line numbers (vecu, tools/frame_source): a whole-string
 * number within [lo, hi], or a one-line error "<prog>: <opt> <text>: expected ..." on stderr.
 */
#ifndef PORT_ARGS_H
#define PORT_ARGS_H

/* 0 and *out = the integer (decimal, 0x hex or 0 octal), or -1 after printing the error. */
int port_parse_long(const char *prog, const char *opt, const char *text, long lo, long hi, long *out);

/* 0 and *out = the finite number, or -1 after printing the error. */
int port_parse_double(const char *prog, const char *opt, const char *text, double lo, double hi,
                      double *out);

#endif /* PORT_ARGS_H */
