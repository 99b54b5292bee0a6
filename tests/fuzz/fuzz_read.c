/*
 * fuzz_read.c -- libFuzzer target for one reader, chosen at build time with
 * -DFUZZ_FORMAT=HBL_FMT_MSH41 (or _OBJ, _OFF, _MEDIT, _VTK); tests/fuzz/run.sh builds
 * one binary per reader. io.c guarantees the readers a NUL at data[size], but they do not
 * rely on it: the input is copied into a buffer of exactly `size` bytes so that
 * AddressSanitizer reports any read past the end. Any crash, sanitizer report, leak or
 * a status that is neither OK nor an error of the input is a bug.
 */
#include "hexbl.h"

#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#ifndef FUZZ_FORMAT
#error "build with -DFUZZ_FORMAT=HBL_FMT_..."
#endif

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    char *buf = malloc(size ? size : 1);
    if (!buf) return 0;
    if (size) memcpy(buf, data, size);
    hbl_soup s;
    hbl_diag d = {0};
    hbl_status st = hbl_read_buffer(buf, size, FUZZ_FORMAT, "fuzz", &s, &d);
    if (st == HBL_OK) {
        /* a soup that reads must be consistent: indices in range, offsets increasing */
        for (int64_t f = 0; f < s.n_faces; f++) {
            if (s.face_off[f + 1] - s.face_off[f] < 3) abort();
            for (int64_t k = s.face_off[f]; k < s.face_off[f + 1]; k++)
                if (s.face_vtx[k] < 0 || s.face_vtx[k] >= s.n_points) abort();
        }
        for (int64_t h = 0; h < 8 * s.n_hexes; h++)
            if (s.hex_vtx[h] < 0 || s.hex_vtx[h] >= s.n_points) abort();
    } else if (st != HBL_ERR_FORMAT && st != HBL_ERR_NOMEM) {
        abort();
    } else if (!d.message[0] || !d.kind[0]) {
        abort(); /* an error always says what and where */
    }
    hbl_soup_free(&s);
    free(buf);
    return 0;
}
