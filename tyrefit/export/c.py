"""Plain C: the model's right-hand side, its Jacobians, the sensor, the heat flows and the RK4 step.

``--c DIR`` writes:

``tyre_model.c``, ``tyre_model.h``
    CasADi's C of the built model's functions, each ``f(x, u, p, c)``: ``tyre_rhs`` (dx/dt),
    ``tyre_jac_x``, ``tyre_jac_u``, ``tyre_jac_p`` (its Jacobians, dense, column-major),
    ``tyre_output`` (the sensor reading), ``tyre_flows`` (every heat flow) and
    ``tyre_step(x, u0, u1, p, c, dt)`` (tyrefit's RK4 step, inputs linear over it).
``tyre.h``, ``tyre.c``
    names, sizes, each corner's fitted parameters, constants and initial state, and one-call
    evaluators with their work arrays (``tyre_eval_rhs``, ``tyre_eval_step``, ...).
``main.c``, ``Makefile``
    an example that integrates one lap from a CSV (``make && ./tyre FL lap.csv``).
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import casadi as ca

from ..outputs import atomic_write_text, output_folder
from .variables import TIME, ExportModel

__all__ = ["C_FILES", "write_c", "c_functions"]

C_FILES = ("tyre_model.c", "tyre_model.h", "tyre.h", "tyre.c", "main.c", "Makefile")
#: evaluator name -> (generated function, its argument names)
_EVAL = {"rhs": "x, u, p, c", "jac_x": "x, u, p, c", "jac_u": "x, u, p, c", "jac_p": "x, u, p, c",
         "output": "x, u, p, c", "flows": "x, u, p, c", "step": "x, u0, u1, p, c, dt"}

_MAIN = r"""/* Integrate one lap of one corner from a CSV: make && ./tyre FL lap.csv > out.csv
   lap.csv: a header line, then rows "time,<the TYRE_INPUT_LIST columns>" (SI units, degC).
   out.csv: time, tread, carcass, sensor [degC] per row. */
#include <stdio.h>
#include <string.h>
#include "tyre.h"

int main(int argc, char** argv) {
  const double *p, *c, *x0;
  double x[TYRE_NX], x1[TYRE_NX], u0[TYRE_NU], u1[TYRE_NU], t0, t1, y;
  FILE* f = argc == 3 ? fopen(argv[2], "r") : NULL;
  if (!f || tyre_corner(argv[1], &p, &c, &x0) || tyre_read_row(f, 1, &t0, u0)) {
    fprintf(stderr, "usage: %s FL|FR|RL|RR lap.csv (columns: time, then %s)\n", argv[0], TYRE_INPUT_LIST);
    return 2;
  }
  memcpy(x, x0, sizeof x);
  for (;;) {
    tyre_eval_output(x, u0, p, c, &y);
    printf("%.17g,%.17g,%.17g,%.17g\n", t0, x[0], x[1], y);
    if (tyre_read_row(f, 0, &t1, u1)) return 0;
    tyre_eval_step(x, u0, u1, p, c, t1 - t0, x1);
    memcpy(x, x1, sizeof x);
    memcpy(u0, u1, sizeof u0);
    t0 = t1;
  }
}
"""

_MAKEFILE = """# build the example: make && ./tyre FL lap.csv > out.csv
CC ?= cc
CFLAGS ?= -O2

tyre: main.c tyre.c tyre_model.c tyre.h tyre_model.h
\t$(CC) $(CFLAGS) -o $@ main.c tyre.c tyre_model.c -lm

clean:
\trm -f tyre
"""


def c_functions(model: ExportModel) -> dict[str, ca.Function]:
    """The built model's functions under their C names (``tyre_rhs``, ...)."""
    b = model.built
    x, u, p, c = b.rhs.sx_in()
    xdot = b.rhs(x, u, p, c)
    named = {"rhs": b.rhs, "output": b.output, "flows": b.flows, "step": b.step}
    out = {f"tyre_{k}": ca.Function(f"tyre_{k}", f.sx_in(), f.call(f.sx_in()), f.name_in(), f.name_out())
           for k, f in named.items()}
    for k, v in (("x", x), ("u", u), ("p", p)):
        out[f"tyre_jac_{k}"] = ca.Function(f"tyre_jac_{k}", [x, u, p, c], [ca.densify(ca.jacobian(xdot, v))],
                                           ["x", "u", "p", "c"], [f"dxdot_d{k}"])
    return out


def _array(values) -> str:
    return "{" + ", ".join(repr(float(v)) for v in values) + "}"


def _strings(names) -> str:
    return "{" + ", ".join(f'"{n}"' for n in names) + "}"


def _header(model: ExportModel, fns: dict[str, ca.Function]) -> str:
    b = model.built
    time_index = b.input_names.index(TIME) if TIME in b.input_names else -1
    csv_inputs = [n for n in b.input_names if n != TIME]
    lines = ["/* The fitted tyre model: " + model.describe().replace("*/", "* /") + " */",
             "#ifndef TYRE_H", "#define TYRE_H", "#include <stdio.h>", '#include "tyre_model.h"', "",
             f"#define TYRE_NX {b.nx}", f"#define TYRE_NU {b.nu}", f"#define TYRE_NP {b.np}",
             f"#define TYRE_NC {len(b.constant_names)}", f"#define TYRE_NQ {len(b.terms)}",
             f"#define TYRE_TIME_INDEX {time_index}  /* the input that is time (-1: none) */",
             f'#define TYRE_INPUT_LIST "{",".join(csv_inputs)}"', "",
             f"static const char* const TYRE_STATES[TYRE_NX] = {_strings(b.state_names)};",
             f"static const char* const TYRE_INPUTS[TYRE_NU] = {_strings(b.input_names)};",
             f"static const char* const TYRE_PARAMS[TYRE_NP] = {_strings(b.param_names)};",
             f"static const char* const TYRE_CONSTANTS[TYRE_NC] = {_strings(b.constant_names)};",
             f"static const char* const TYRE_FLOWS[TYRE_NQ] = {_strings(b.term_names)};", ""]
    for c in model.corners:
        lines += [f"static const double TYRE_P_{c}[TYRE_NP] = {_array(model.parameter_vector(c))};",
                  f"static const double TYRE_C_{c}[TYRE_NC] = {_array(model.constants(c))};",
                  f"static const double TYRE_X0_{c}[TYRE_NX] = {_array(model.initial_state(c))};"]
    lines += ["", "/* the fitted values of a corner (FL, FR, RL, RR); non-zero if it was not exported */",
              "int tyre_corner(const char* corner, const double** p, const double** c, const double** x0);",
              "/* one CSV row: time, then the inputs but time; skip_header: read past a header line first */",
              "int tyre_read_row(FILE* f, int skip_header, double* t, double* u);"]
    for k, args in _EVAL.items():
        outs = ", ".join(f"double* {n}" for n in fns[f"tyre_{k}"].name_out())
        ins = ", ".join(f"double {a}" if a == "dt" else f"const double* {a}" for a in args.split(", "))
        lines.append(f"int tyre_eval_{k}({ins}, {outs});")
    return "\n".join(lines + ["#endif", ""])


def _source(model: ExportModel, fns: dict[str, ca.Function]) -> str:
    work = {k: max(int(getattr(f, a)()) for f in fns.values()) for k, a in
            (("arg", "sz_arg"), ("res", "sz_res"), ("iw", "sz_iw"), ("w", "sz_w"))}
    lines = ['#include <string.h>', '#include "tyre.h"', "",
             f"static const casadi_real* tyre_arg[{work['arg'] + 1}];",
             f"static casadi_real* tyre_res[{work['res'] + 1}];",
             f"static casadi_int tyre_iw[{work['iw'] + 1}];", f"static casadi_real tyre_w[{work['w'] + 1}];", "",
             "int tyre_corner(const char* corner, const double** p, const double** c, const double** x0) {",
             "  if (!corner) return 1;"]
    for c in model.corners:
        lines.append(f'  if (!strcmp(corner, "{c}")) {{ *p = TYRE_P_{c}; *c = TYRE_C_{c}; *x0 = TYRE_X0_{c}; '
                     "return 0; }")
    lines += ["  return 1;", "}", "",
              "int tyre_read_row(FILE* f, int skip_header, double* t, double* u) {",
              "  int i, ch;",
              "  if (skip_header) while ((ch = fgetc(f)) != '\\n') if (ch == EOF) return 1;",
              "  if (fscanf(f, \"%lf\", t) != 1) return 1;",
              "  for (i = 0; i < TYRE_NU; ++i) {",
              "    if (i == TYRE_TIME_INDEX) { u[i] = *t; continue; }",
              "    if (fscanf(f, \" ,%lf\", u + i) != 1) return 1;",
              "  }",
              "  return 0;", "}", ""]
    for k, args in _EVAL.items():
        fn = fns[f"tyre_{k}"]
        outs = fn.name_out()
        ins = ", ".join(f"double {a}" if a == "dt" else f"const double* {a}" for a in args.split(", "))
        sig = ", ".join(f"double* {n}" for n in outs)
        body = [f"  tyre_arg[{i}] = {'&dt' if a == 'dt' else a};" for i, a in enumerate(args.split(", "))]
        body += [f"  tyre_res[{i}] = {n};" for i, n in enumerate(outs)]
        lines += [f"int tyre_eval_{k}({ins}, {sig}) {{", *body,
                  f"  return tyre_{k}(tyre_arg, tyre_res, tyre_iw, tyre_w, 0);", "}", ""]
    return "\n".join(lines)


def write_c(model: ExportModel, folder: str | Path) -> Path:
    """Write the C export of ``model`` into ``folder`` (created if needed), each file atomically."""
    out = output_folder(folder, "--c")
    fns = c_functions(model)
    cg = ca.CodeGenerator("tyre_model.c", {"with_header": True, "casadi_real": "double", "casadi_int": "long long int"})
    for fn in fns.values():
        cg.add(fn)
    with tempfile.TemporaryDirectory(prefix="tyrefit-c-") as tmp:
        cg.generate(str(tmp) + os.sep)
        generated = {n: Path(tmp, n).read_text() for n in ("tyre_model.c", "tyre_model.h")}
    texts = {**generated, "tyre.h": _header(model, fns), "tyre.c": _source(model, fns), "main.c": _MAIN,
             "Makefile": _MAKEFILE}
    for name in C_FILES:
        atomic_write_text(out / name, texts[name])
    return out
