/* What is derived from the variables table as a whole rather than row by row. */
#include "variables.h"

#include <stddef.h>
#include <stdint.h>
#include <stdio.h>

/* The table as text: any change to a name, start value, range, unit or causality changes the instantiation token. */
#define WM_ROW_TEXT(...) #__VA_ARGS__,
static const char *const table_rows[] = {WM_REALS(WM_ROW_TEXT) WM_BOOLEANS(WM_ROW_TEXT)};
#undef WM_ROW_TEXT

/* One line of text into both hashes: its characters, then a newline. */
static void hash_line(uint64_t h[2], const char *text) {
    for (const char *c = text;; c++) {
        const unsigned char byte = *c ? (unsigned char)*c : (unsigned char)'\n';
        h[0] = (h[0] ^ byte) * 1099511628211ULL;
        h[1] = (h[1] ^ byte) * 1099511628211ULL;
        if (!*c) return;
    }
}

void wm_guid_variant(const char *variant, char out[WM_GUID_SIZE]) {
    /* Two 64-bit FNV-1a hashes with different offsets give the 128 bits of a GUID. */
    uint64_t h[2] = {14695981039346656037ULL, 1099511628211ULL * 31ULL};
    for (size_t row = 0; row < sizeof table_rows / sizeof table_rows[0]; row++) hash_line(h, table_rows[row]);
    if (*variant) hash_line(h, variant); /* nothing for none, so that wm_guid stays the hash of the table alone */
    snprintf(out, WM_GUID_SIZE, "{%08x-%04x-%04x-%04x-%012llx}", (unsigned)(h[0] >> 32),
             (unsigned)(h[0] >> 16) & 0xffffu, (unsigned)h[0] & 0xffffu, (unsigned)(h[1] >> 48),
             (unsigned long long)(h[1] & 0xffffffffffffULL));
}

void wm_guid(char out[WM_GUID_SIZE]) { wm_guid_variant("", out); }
