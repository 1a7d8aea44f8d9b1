"""Copy a WITSML 1.4.1 log keeping only some curves (for the test fixtures in tests/data/volve).

Usage: python tools/reduce_witsml_log.py IN.xml OUT.xml MNEMONIC [MNEMONIC ...]

Every row is kept, and every kept cell is copied as text, unchanged; the other curves'
``logCurveInfo`` and cells are dropped, and so is everything after ``</logData>`` but the
closing tags. The importer reads the copy to the same inputs as the original.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

_INFO = re.compile(r"<logCurveInfo\b.*?</logCurveInfo>", re.DOTALL)
_MNEMONIC = re.compile(r"<mnemonic>([^<]*)</mnemonic>")


def reduce_log(text: str, keep: list[str]) -> str:
    head, rest = text.split("<logData>", 1)
    data, _ = rest.split("</logData>", 1)
    infos = [m.group(0) for m in _INFO.finditer(head)]
    kept_infos = [i for i in infos if (m := _MNEMONIC.search(i)) and m.group(1) in keep]
    start = head.find(infos[0])
    lead = _INFO.sub("", head[start:])  # the header elements between the curve infos (none here)
    head = head[:start] + "".join(kept_infos) + lead
    mnemonics = re.search(r"<mnemonicList>([^<]*)</mnemonicList>", data)
    units = re.search(r"<unitList>([^<]*)</unitList>", data)
    if mnemonics is None or units is None:
        raise SystemExit("reduce_witsml_log: no mnemonicList/unitList")
    names = mnemonics.group(1).split(",")
    cols = [names.index(k) for k in keep]
    unit_list = units.group(1).split(",")
    rows = re.findall(r"<data>([^<]*)</data>", data)
    out_rows = "".join("<data>" + ",".join(r.split(",")[c] for c in cols) + "</data>" for r in rows)
    return (head + "<logData><mnemonicList>" + ",".join(keep) + "</mnemonicList><unitList>"
            + ",".join(unit_list[c] for c in cols) + "</unitList>" + out_rows + "</logData></log></logs>\n")


def main() -> int:
    src, dst, *keep = sys.argv[1:]
    Path(dst).write_text(reduce_log(Path(src).read_text(encoding="utf-8"), keep), encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
