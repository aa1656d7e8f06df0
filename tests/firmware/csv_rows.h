/*
 * csv_rows.h - the bit-exact vector checkers' one driver (est_vector_check.c,
 * sens_vector_check.c): open the file named on the command line, parse its integer rows, step the
 * module on each and compare its outputs with the golden ones. Test code.
 */
#ifndef CSV_ROWS_H
#define CSV_ROWS_H

#include <stdio.h>
#include <stdlib.h>

/* The vector named by argv[1], or NULL after printing why (usage or the open error). */
static FILE *csv_open(int argc, char **argv)
{
    if (argc != 2) {
        fprintf(stderr, "usage: %s FILE.csv\n", argv[0]);
        return NULL;
    }
    FILE *fp = fopen(argv[1], "r");
    if (fp == NULL) {
        perror(argv[1]);
    }
    return fp;
}

/* v[0..n-1] <- the first n integers of a comma-separated line; -1 when one is missing. */
static int csv_parse_row(const char *line, long long *v, int n)
{
    const char *p = line;
    for (int i = 0; i < n; i++) {
        char *end = NULL;
        v[i] = strtoll(p, &end, 10);
        if (end == p) {
            return -1;
        }
        p = (*end == ',') ? end + 1 : end;
    }
    return 0;
}

/* A line that is no data row: the header comment, the column names, an empty line. */
static int csv_skip(const char *line)
{
    return (line[0] == '#') || (line[0] == 'k') || (line[0] == '\n');
}

#define CSV_COLS_MAX 32

/* A core module checked against its golden model's vector: each row holds n_in inputs (k first),
 * then the n_out golden outputs. `step` runs the module on a row's inputs, writes its outputs to
 * got[] and returns 1 for a row to count (`counted`: a saturation, a fault), else 0. */
typedef struct {
    const char *init_name;     /* the init function, named when it refuses the configuration */
    int (*init)(void);         /* 0: the generated configuration is accepted */
    int n_in;
    int n_out;
    int (*step)(const long long *v, long long *got);
    const char *step_name;
    const char *counted;
} csv_check_t;

/* The checker's main: exit 0 when every output of every row is identical, 1 on a difference, 2
 * on a usage, file, configuration or row error. */
static int csv_check_main(int argc, char **argv, const csv_check_t *c)
{
    FILE *fp = csv_open(argc, argv);
    if (fp == NULL) {
        return 2;
    }
    if (c->init() != 0) {
        fprintf(stderr, "%s: %s refused the generated configuration\n", argv[1], c->init_name);
        fclose(fp);
        return 2;
    }
    char line[1024];
    long rows = 0, counted = 0;
    int bad = 0;
    while ((bad == 0) && (fgets(line, (int)sizeof line, fp) != NULL)) {
        if (csv_skip(line)) {
            continue;
        }
        long long v[CSV_COLS_MAX];
        if (csv_parse_row(line, v, c->n_in + c->n_out) != 0) {
            fprintf(stderr, "%s: bad row: %s", argv[1], line);
            fclose(fp);
            return 2;
        }
        long long got[CSV_COLS_MAX];
        counted += c->step(v, got);
        for (int i = 0; i < c->n_out; i++) {
            if (got[i] != v[c->n_in + i]) {
                fprintf(stderr, "  k=%lld column %d: C %lld, golden %lld\n", v[0], c->n_in + i, got[i],
                        v[c->n_in + i]);
                bad = 1;
            }
        }
        rows++;
    }
    fclose(fp);
    printf("%s: %ld rows (%ld %s), C %s == golden bit for bit: %s\n", argv[1], rows, counted, c->counted,
           c->step_name, ((bad == 0) && (rows > 0)) ? "PASS" : "FAIL");
    return ((bad == 0) && (rows > 0)) ? 0 : 1;
}

#endif /* CSV_ROWS_H */
