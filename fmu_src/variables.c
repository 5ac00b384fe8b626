/* What is derived from the variables table as a whole rather than row by row. */
#include "variables.h"

#include <stddef.h>
#include <stdint.h>
#include <stdio.h>

/* The table as text: any change to a name, start value, range, unit or causality changes the instantiation token. */
#define WM_ROW_TEXT(...) #__VA_ARGS__,
static const char *const table_rows[] = {WM_REALS(WM_ROW_TEXT) WM_BOOLEANS(WM_ROW_TEXT)};
#undef WM_ROW_TEXT

void wm_guid(char out[WM_GUID_SIZE]) {
    /* Two 64-bit FNV-1a hashes with different offsets give the 128 bits of a GUID. */
    uint64_t h1 = 14695981039346656037ULL, h2 = 1099511628211ULL * 31ULL;
    for (size_t row = 0; row < sizeof table_rows / sizeof table_rows[0]; row++) {
        for (const char *c = table_rows[row]; *c; c++) {
            h1 = (h1 ^ (unsigned char)*c) * 1099511628211ULL;
            h2 = (h2 ^ (unsigned char)*c) * 1099511628211ULL;
        }
        h1 = (h1 ^ (unsigned char)'\n') * 1099511628211ULL;
        h2 = (h2 ^ (unsigned char)'\n') * 1099511628211ULL;
    }
    snprintf(out, WM_GUID_SIZE, "{%08x-%04x-%04x-%04x-%012llx}", (unsigned)(h1 >> 32), (unsigned)(h1 >> 16) & 0xffffu,
             (unsigned)h1 & 0xffffu, (unsigned)(h2 >> 48), (unsigned long long)(h2 & 0xffffffffffffULL));
}
