/* io_stub.c -- TEMPORARY: placeholders until the readers and writers land (the io work
 * replaces this file with io_msh.c, io_obj.c, io_off.c, io_medit.c, io_vtk.c). */
#include "hbl_internal.h"
#define STUB_R(fn) hbl_status fn(const char *data, size_t size, const char *name, hbl_soup *out, hbl_diag *d) \
  { (void)data; (void)size; (void)out; return hbli_fail(d, HBL_ERR_INTERNAL, "not-implemented", 0, 0, "%s: reader not implemented yet", name); }
#define STUB_W(fn) hbl_status fn(FILE *f, const hbl_soup *s, const hbl_write_options *o, hbl_diag *d) \
  { (void)f; (void)s; (void)o; return hbli_fail(d, HBL_ERR_INTERNAL, "not-implemented", 0, 0, "writer not implemented yet"); }
STUB_R(hbli_read_obj) STUB_R(hbli_read_off) STUB_R(hbli_read_vtk)
STUB_W(hbli_write_vtk) STUB_W(hbli_write_obj) STUB_W(hbli_write_off)
