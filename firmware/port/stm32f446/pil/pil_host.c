/* pil_host.c - host driver of the PIL comparison: same vector_runner.c, built with gcc. */
#include <stdio.h>
#include <string.h>
#include "vector_runner.h"

int main(int argc, char **argv)
{
    int rc = 0;
    for (int i = 1; i < argc; i++) {
        const int r = (strcmp(argv[i], "--synthetic") == 0) ? vr_run_synthetic(stdout, NULL)
                      : (strstr(argv[i], "/est/") != NULL)    ? vr_run_est_csv(argv[i], stdout, NULL)
                      : (strstr(argv[i], "/sens/") != NULL)   ? vr_run_sens_csv(argv[i], stdout, NULL)
                                                              : vr_run_csv(argv[i], stdout, NULL);
        if (r != 0) {
            rc = 1;
        }
    }
    return rc;
}
