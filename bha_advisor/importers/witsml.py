"""WITSML 1.4.1 ``trajectory`` and ``log`` objects (XML, parsed with defusedxml).

Trajectory: every ``trajectoryStation`` with ``md``, ``incl`` and ``azi``, each converted from
its own ``uom`` attribute; stations lacking one of the three are skipped and counted.
Log: ``logCurveInfo`` (mnemonic, unit, per-curve nullValue) and ``logData`` (``mnemonicList``,
``unitList``, comma-separated ``data`` rows, read as a stream); the index curve and
``indexType`` (measured depth or date time) tell the importer what the index is. DTDs and entities are refused
(no entity expansion bombs, no external entities).
"""

from __future__ import annotations

import io
import xml.etree.ElementTree as ET
from dataclasses import replace

import defusedxml
from defusedxml import ElementTree as DefusedET

from bha_advisor.errors import InvalidInputError
from bha_advisor.importers.common import (
    RawTable,
    SurveyList,
    SurveyStation,
    check_station,
    finish_surveys,
)
from bha_advisor.importers.unit_table import ANGLE, LENGTH, factor_to_si
from bha_advisor.io.numbers import read_number

DEPTH_INDEX_TYPES = ("measured depth", "vertical depth", "length", "other")
TIME_INDEX_TYPES = ("date time",)
ELAPSED_INDEX_TYPES = ("elapsed time",)


def _local(tag: str) -> str:
    return tag.rsplit("}", 1)[-1]


def parse_xml(text: str, source: str) -> ET.Element:
    """The XML root; a DTD, entities, external references or bad XML are an InvalidInputError."""
    try:
        root: ET.Element = DefusedET.fromstring(text, forbid_dtd=True, forbid_entities=True,
                                                forbid_external=True)
    except defusedxml.DefusedXmlException as exc:
        raise InvalidInputError(f"{source} XML", type(exc).__name__, "WITSML without DTD or entities",
                                "refused by defusedxml") from None
    except ET.ParseError as exc:
        raise InvalidInputError(f"{source} XML", str(exc), "well-formed XML") from None
    except ValueError as exc:  # e.g. an encoding declaration in a str
        raise InvalidInputError(f"{source} XML", str(exc), "well-formed XML") from None
    version = root.get("version")
    if version is not None and not version.startswith("1."):
        raise InvalidInputError(f"{source} WITSML version", version, "1.4.1 (1.x)")
    return root


def _children(el: ET.Element, name: str) -> list[ET.Element]:
    return [c for c in el if _local(c.tag) == name]


def _child(el: ET.Element, name: str) -> ET.Element | None:
    for c in el:
        if _local(c.tag) == name:
            return c
    return None


def _text(el: ET.Element, name: str) -> str | None:
    c = _child(el, name)
    return None if c is None or c.text is None else c.text.strip()


def _the_one(root: ET.Element, name: str, source: str) -> ET.Element:
    found = [root] if _local(root.tag) == name else [e for e in root.iter() if _local(e.tag) == name]
    if len(found) != 1:
        raise InvalidInputError(f"{source} <{name}> elements", len(found), "exactly one",
                                f"not a WITSML {name} object" if not found else "split the file")
    return found[0]


def _measure(st: ET.Element, name: str, dim: str, where: str) -> float | None:
    el = _child(st, name)
    if el is None or el.text is None or not el.text.strip():
        return None
    uom = el.get("uom")
    if uom is None:
        raise InvalidInputError(f"{where} <{name}> uom", None, "a unit attribute (uom)")
    try:
        v = read_number(el.text, words=True)
    except ValueError:
        raise InvalidInputError(f"{where} <{name}>", el.text.strip()[:40], "a number") from None
    return v * factor_to_si(uom, dim, f"{where} <{name}>")


def parse_trajectory(text: str, source: str) -> SurveyList:
    """The stations of a WITSML 1.4.1 trajectory, in SI, sorted by md.

    Raises:
        InvalidInputError: bad XML, a DTD/entity, not exactly one trajectory, a value that is
            not a number, an unknown unit, an out-of-range station, no complete station.
    """
    traj = _the_one(parse_xml(text, source), "trajectory", source)
    stations: list[SurveyStation] = []
    skipped: dict[str, int] = {}
    for k, st in enumerate(_children(traj, "trajectoryStation"), start=1):
        where = f"{source} trajectoryStation {st.get('uid') or k}"
        md = _measure(st, "md", LENGTH, where)
        inc = _measure(st, "incl", ANGLE, where)
        azi = _measure(st, "azi", ANGLE, where)
        if md is None or inc is None or azi is None:
            skipped["incomplete station"] = skipped.get("incomplete station", 0) + 1
            continue
        stations.append(check_station(SurveyStation(md, inc, azi), where))
    return finish_surveys(source, stations, skipped, _text(traj, "aziRef") or "unknown")


def parse_log(text: str, source: str) -> RawTable:
    """The curves of a WITSML 1.4.1 log as named columns with their declared units.

    Read as a stream of elements (defusedxml ``iterparse``): each ``<data>`` row goes into the
    columns' compact storage (:class:`~.csv_log.CellStore`) and is dropped from the tree, so a
    long log costs its columns, not an element per row. ``nullValue``, ``logCurveInfo``,
    ``mnemonicList`` and ``unitList`` come before the rows (the schema's order).

    Raises:
        InvalidInputError: bad XML, a DTD/entity, not exactly one log, no logData, repeated
            mnemonics, a curve list after the rows, no data row.
    """
    from bha_advisor.importers.csv_log import CellStore

    stack: list[ET.Element] = []
    logs = 0
    log: ET.Element | None = None
    data_blocks = 0
    mnemonics: list[str] | None = None
    units: list[str | None] = []
    stores: list[CellStore] = []
    skipped: dict[str, int] = {}
    rows = 0
    log_null: str | None = None

    def start_rows(data: ET.Element) -> None:
        nonlocal mnemonics, units, stores, log_null
        assert log is not None
        log_null = _text(log, "nullValue")
        curve_unit: dict[str, str | None] = {}
        curve_null: dict[str, str] = {}
        for info in _children(log, "logCurveInfo"):
            mn = _text(info, "mnemonic")
            if mn is None:
                raise InvalidInputError(f"{source} logCurveInfo {info.get('uid')}", None, "a <mnemonic>")
            curve_unit[mn] = _text(info, "unit")
            null = _text(info, "nullValue")
            if null is not None:
                curve_null[mn] = null
        mnem_text = _text(data, "mnemonicList")
        if mnem_text is None:
            raise InvalidInputError(f"{source} <mnemonicList>", None,
                                    "the curve names of the data rows, before the rows")
        mnemonics = [m.strip() for m in mnem_text.split(",")]
        if len(set(mnemonics)) != len(mnemonics):
            raise InvalidInputError(f"{source} <mnemonicList>", mnem_text[:80], "unique mnemonics")
        unit_text = _text(data, "unitList")
        units = ([u.strip() for u in unit_text.split(",")] if unit_text is not None
                 else [curve_unit.get(m) for m in mnemonics])
        if len(units) != len(mnemonics):
            raise InvalidInputError(f"{source} <unitList>", unit_text,
                                    f"{len(mnemonics)} units, one per mnemonic")
        nulls = ("",) if log_null is None else ("", log_null)
        stores = [CellStore(nulls + ((curve_null[m],) if m in curve_null else ())) for m in mnemonics]

    try:
        for event, el in DefusedET.iterparse(io.StringIO(text), events=("start", "end"), forbid_dtd=True,
                                             forbid_entities=True, forbid_external=True):
            name = _local(el.tag)
            if event == "start":
                if not stack:
                    version = el.get("version")
                    if version is not None and not version.startswith("1."):
                        raise InvalidInputError(f"{source} WITSML version", version, "1.4.1 (1.x)")
                if name == "log":
                    logs += 1
                    log = log if log is not None else el
                elif name == "logData" and stack and stack[-1] is log:
                    data_blocks += 1
                stack.append(el)
                continue
            stack.pop()
            parent = stack[-1] if stack else None
            if (name != "data" or parent is None or _local(parent.tag) != "logData" or len(stack) < 2
                    or stack[-2] is not log or data_blocks != 1):
                continue
            if mnemonics is None:
                start_rows(parent)
            assert mnemonics is not None
            cells = (el.text or "").split(",")
            parent.remove(el)  # the row is in the columns now: drop its element
            if len(cells) != len(mnemonics):
                key = "short row (truncated?)" if len(cells) < len(mnemonics) else "row with extra cells"
                skipped[key] = skipped.get(key, 0) + 1
                continue
            for store, cell in zip(stores, cells, strict=True):
                store.append(cell)
            rows += 1
    except defusedxml.DefusedXmlException as exc:
        raise InvalidInputError(f"{source} XML", type(exc).__name__, "WITSML without DTD or entities",
                                "refused by defusedxml") from None
    except ET.ParseError as exc:
        raise InvalidInputError(f"{source} XML", str(exc), "well-formed XML") from None
    except ValueError as exc:
        if isinstance(exc, InvalidInputError):
            raise
        raise InvalidInputError(f"{source} XML", str(exc), "well-formed XML") from None
    if logs != 1:
        raise InvalidInputError(f"{source} <log> elements", logs, "exactly one",
                                "not a WITSML log object" if not logs else "split the file")
    assert log is not None
    if data_blocks != 1:
        raise InvalidInputError(f"{source} <logData> elements", data_blocks, "exactly one")
    if mnemonics is None:
        data = _child(log, "logData")
        assert data is not None
        start_rows(data)
    if not rows:
        raise InvalidInputError(f"{source} <data> rows", 0, "at least one data row")
    assert mnemonics is not None
    index_name = _text(log, "indexCurve")
    index_type = (_text(log, "indexType") or "").lower()
    kind = ("time" if index_type in TIME_INDEX_TYPES or index_type in ELAPSED_INDEX_TYPES
            else "depth" if index_type in DEPTH_INDEX_TYPES else None)
    columns = {m: replace(store.column(m), unit=units[k] or None)
               for k, (m, store) in enumerate(zip(mnemonics, stores, strict=True))}
    nulls = ("",) if log_null is None else ("", log_null)
    return RawTable(source, columns, rows, nulls, skipped,
                    index_name if index_name in columns else None, kind)
