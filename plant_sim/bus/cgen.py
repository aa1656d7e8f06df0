"""The C code of the DBC facts cantools' generator does not emit: the fault word of ECU_Status
and the names of its value tables.

`cantools generate_c_source` gives one struct field per ST_Flt* signal; the core keeps the flags
as one 32-bit word. This writes firmware/generated/suspension_flags.{h,c}: an `ECU_FAULT_<NAME>`
mask per flag (the order and names of plant_sim.bus.flags) and the two copies between the word
and the struct fields, so the core never names a flag position; and for each VAL_ table of
ECU_Status an initialiser of its names indexed by value (`<DB>_<SIGNAL>_NAMES`, for the ports'
logs: cantools emits the values as `_CHOICE` macros but not their names).

CLI:  python -m plant_sim.bus.cgen --dbc dbc/suspension.dbc --out firmware/generated
"""
from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from cantools.database.can.c_source import camel_to_snake_case

from plant_sim.bus.flags import STATUS_MESSAGE, Flag, FlagError, load_flags
from plant_sim.dbcfile import load_dbc
from plant_sim.paths import DBC_PATH

BASENAME = "suspension_flags"


def _comment(text: str) -> str:
    return text.replace("*/", "* /")


def name_tables(dbc_path: Path) -> dict[str, list[str]]:
    """signal -> its VAL_ names by value 0..n-1, for every ECU_Status signal with a value table."""
    tables = {}
    for sig in load_dbc(dbc_path).get_message_by_name(STATUS_MESSAGE).signals:
        if sig.choices:
            values = sorted(int(v) for v in sig.choices)
            if values != list(range(len(values))):
                raise FlagError(f"{STATUS_MESSAGE}.{sig.name}: VAL_ values {values} are not 0..n-1")
            tables[sig.name] = [str(sig.choices[v]) for v in values]
    return tables


def render(flags: Sequence[Flag], tables: dict[str, list[str]], database: str,
           dbc_name: str) -> tuple[str, str]:
    """(header, source) for `database` (cantools' prefix: the DBC file's stem)."""
    struct = f"struct {database}_{camel_to_snake_case(STATUS_MESSAGE)}_t"
    setter = f"{database}_{camel_to_snake_case(STATUS_MESSAGE)}_flags_set"
    getter = f"{database}_{camel_to_snake_case(STATUS_MESSAGE)}_flags_get"
    guard = f"{BASENAME.upper()}_H"
    masks = "\n".join(f"#define ECU_FAULT_{f.name} (0x{f.mask:08X}U)  /* {f.signal} (start bit {f.start}): "
                      f"{_comment(f.comment)} */" for f in flags)
    names = "\n".join(
        f"#define {database.upper()}_{camel_to_snake_case(sig).upper()}_COUNT ({len(t)}U)\n"
        f"#define {database.upper()}_{camel_to_snake_case(sig).upper()}_NAMES "
        "{ " + ", ".join(f'"{n}"' for n in t) + " }" for sig, t in tables.items())
    head = f"""/*
 * {BASENAME}.h - GENERATED from {dbc_name} by plant_sim/bus/cgen.py. Do not edit; `make` regenerates it.
 *
 * The ECU's fault word (uint32_t): bit i is the i-th one-bit ST_Flt* signal of {STATUS_MESSAGE} in
 * start-bit order, latched from one {STATUS_MESSAGE} to the next.
 */
#ifndef {guard}
#define {guard}

#include <stdint.h>
#include "{database}.h"

{masks}

/* Names of the {STATUS_MESSAGE} value tables, indexed by value. */
{names}

/* The ST_Flt* fields of msg_p <- the bits of fault_word. */
void {setter}({struct} *msg_p, uint32_t fault_word);

/* The fault word of an unpacked {STATUS_MESSAGE}. */
uint32_t {getter}(const {struct} *msg_p);

#endif /* {guard} */
"""
    sets = "\n".join(f"    msg_p->{camel_to_snake_case(f.signal)} = ((fault_word & ECU_FAULT_{f.name}) != 0U) ? 1U : 0U;"
                     for f in flags)
    gets = "\n".join(f"    if (msg_p->{camel_to_snake_case(f.signal)} != 0U) {{\n"
                     f"        fault_word |= ECU_FAULT_{f.name};\n    }}" for f in flags)
    src = f"""/*
 * {BASENAME}.c - GENERATED from {dbc_name} by plant_sim/bus/cgen.py. Do not edit.
 */
#include "{BASENAME}.h"

void {setter}({struct} *msg_p, uint32_t fault_word)
{{
{sets}
}}

uint32_t {getter}(const {struct} *msg_p)
{{
    uint32_t fault_word = 0U;
{gets}
    return fault_word;
}}
"""
    return head, src


def write(dbc_path: Path, out_dir: Path) -> list[Path]:
    head, src = render(load_flags(dbc_path), name_tables(dbc_path), dbc_path.stem, f"dbc/{dbc_path.name}")
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = [out_dir / f"{BASENAME}.h", out_dir / f"{BASENAME}.c"]
    for path, text in zip(paths, (head, src)):
        path.write_text(text)
    return paths


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m plant_sim.bus.cgen", description=__doc__.splitlines()[0])
    ap.add_argument("--dbc", type=Path, default=DBC_PATH)
    ap.add_argument("--out", type=Path, required=True, help="directory for suspension_flags.{h,c}")
    args = ap.parse_args(argv)
    try:
        for path in write(args.dbc, args.out):
            print(f"cgen: wrote {path}")
    except (FlagError, OSError, KeyError) as exc:
        print(f"cgen: error: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
