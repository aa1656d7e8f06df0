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

/* 0 and key[0..n-1] = the key in the file at path: its first line that is not empty or a '#'
 * comment, exactly 2n hex digits (key[0] first); or -1 after a one-line error naming the file. */
int port_read_key(const char *prog, const char *opt, const char *path, unsigned char *key, unsigned n);

#endif /* PORT_ARGS_H */
