/*
 * csv_rows.h - the integer CSV rows of the bit-exact vector checkers (est_vector_check.c,
 * sens_vector_check.c): open the file named on the command line, parse one row. Test code.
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

#endif /* CSV_ROWS_H */
