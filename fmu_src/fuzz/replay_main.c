#define _POSIX_C_SOURCE 200809L
/* Replays every file of the given folders through the fuzz target, without libFuzzer: the regression test of all
 * crash inputs the fuzzer ever found (fuzz/regressions) and of the seeds (fuzz/seeds).  Run under the sanitizer
 * build to get the same checks as the fuzzer. */
#include <dirent.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int main(int argc, char **argv) {
    int files = 0;
    for (int a = 1; a < argc; a++) {
        DIR *d = opendir(argv[a]);
        if (!d) continue;
        struct dirent *e;
        while ((e = readdir(d)) != NULL) {
            if (e->d_name[0] == '.') continue;
            char path[4096];
            snprintf(path, sizeof path, "%s/%s", argv[a], e->d_name);
            FILE *f = fopen(path, "rb");
            if (!f) continue;
            uint8_t *buf = (uint8_t *)malloc(1 << 20);
            const size_t n = buf ? fread(buf, 1, 1 << 20, f) : 0;
            fclose(f);
            if (!buf) return 1;
            LLVMFuzzerTestOneInput(buf, n);
            free(buf);
            files++;
        }
        closedir(d);
    }
    printf("replayed %d inputs\n", files);
    return 0;
}
