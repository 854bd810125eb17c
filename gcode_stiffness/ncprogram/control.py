"""Control flow: o-word subroutines, loops and conditionals, Fanuc ``O``/``M98``/``M99`` subprograms.

A mixin of :class:`~gcode_stiffness.ncprogram.interpreter.Interpreter`: it uses the interpreter's state
(``self``) and is not meant to be used alone.
"""

from __future__ import annotations

import math

from gcode_stiffness.errors import NCProgramError
from gcode_stiffness.ncprogram.expressions import ExprError
from gcode_stiffness.ncprogram.modal import (
    _OWORD_RE,
    MAX_CALL_DEPTH,
    _Frame,
)


def _is_percent(text: str) -> bool:
    s = text.lstrip(" \t")
    return s.startswith("%")


class ControlMixin:
    """Control flow: o-words, loops, conditionals, Fanuc subprograms."""

    # ------------------------------------------------------------------ o-words
    def _oword_at(self, j: int):
        text = self._get(j)
        if text is None:
            return None
        mt = _OWORD_RE.match(text)
        if mt is None:
            return None
        lab = mt.group(1)
        label = int(lab) if lab.isdigit() else "".join(lab[1:-1].split()).lower()
        kw = "".join((mt.group(2) or "").split()).lower()
        return label, (kw or None)

    def _find(self, label, keywords, start: int, what: str) -> int:
        # lines before _lines_base were released: none of them is an o-word line or a closing % (Interpreter)
        j = max(start, self._lines_base)
        while True:
            text = self._get(j)
            if text is None or (
                self.open_percent_at is not None
                and j > self.open_percent_at
                and (not self.segments or j < self.segments[0][0])
                and _is_percent(text)
            ):
                raise self.err(1, f"No matching o{self._label(label)} {what} found before the end of the program")
            if "o" in text or "O" in text:
                ow = self._oword_at(j)
                if ow is not None and ow[0] == label and ow[1] in keywords:
                    # skipped lines count as executed blocks, so skipping inside a loop is bounded too
                    self._spend((j - start) // 16)
                    return j
            j += 1

    @staticmethod
    def _label(label) -> str:
        return str(label) if isinstance(label, int) else f"<{label}>"

    def _cond(self, args, kw: str, col: int, fns=None) -> float:
        if len(args) != 1:
            raise self.err(col, f"o-word {kw} needs one [condition]")
        return self._call(fns[0]) if fns else self._eval(args[0])

    def _call(self, fn) -> float:
        """A compiled expression's value, its errors as the interpreter's (see :meth:`_eval`)."""
        try:
            return fn()
        except ExprError as exc:
            raise self.err(exc.column, exc.reason) from None

    def _exec_oword(self, i: int, oword, fns=None, label_fn=None) -> int:
        """Run an o-word line; ``fns``/``label_fn``: its expressions compiled (:mod:`.compiled`), else evaluated."""
        label, kw, args, col = oword
        if isinstance(label, tuple):  # a computed number (O[#2*10] call)
            value = self._call(label_fn) if label_fn is not None else self._eval(label[1])
            label = round(value)
            if abs(value - label) > 1e-6 or label < 0:
                raise self.err(col, f"Computed o-word number is not a non-negative integer: {value:g}")
        loops = self.loops
        if kw is None:
            self.fanuc.setdefault(label, i)
            self.message(f"program O{label}", "program")
            if not self.calls:
                self.fanuc_main = True
            return i + 1
        if kw == "sub":
            if self.fanuc_main and not self.calls:
                raise self.err(col, f"o{self._label(label)} sub found in illegal location: inside the O main program "
                               "before its M2/M30")  # fmt: skip
            if self.subs.get(label, i) != i:
                saved = self._line
                self._line = self.subs[label] + 1
                where = self._seq_line()
                self._line = saved
                raise self.err(col, f"redefining sub: o{self._label(label)} already defined in line {where}")
            self.subs[label] = i
            return self._find(label, {"endsub"}, i + 1, "endsub") + 1
        if kw in ("endsub", "return"):
            frame = self.calls[-1] if self.calls else None
            if frame is None or frame.kind != "sub":
                raise self.err(col, f"o{self._label(label)} {kw} outside a subroutine call")
            # #<_value> is the returned value, 0 for a plain return (LinuxCNC)
            if args:
                self.named_global["_value"] = self._call(fns[0]) if fns else self._eval(args[0])
            else:
                self.named_global["_value"] = 0.0
            self.named_global["_value_returned"] = 1.0 if args else 0.0
            return self._return()
        if kw == "call":
            start = self.subs.get(label)
            if start is None:
                try:
                    start = self._find(label, {"sub"}, 0, "sub (unknown subroutine)")
                except NCProgramError:
                    # o<name> call of name.ngc on the subroutine path (LinuxCNC's SUBROUTINE_PATH)
                    seg = self._load_sub_file(str(label)) if self.subroutine_path else None
                    if seg is None:
                        raise
                    start = self._find(label, {"sub"}, seg, "sub in its subroutine file")
                self.subs[label] = start
            if len(self.calls) >= MAX_CALL_DEPTH:
                raise self.err(col, f"Subroutine calls nested deeper than {MAX_CALL_DEPTH}")
            if len(args) > 30:
                raise self.err(col, "More than 30 subroutine arguments")
            values = [self._call(f) for f in fns] if fns else [self._eval(a) for a in args]
            frame = _Frame("sub", label, i + 1, start, 1, self.local_numbered, self.named_local, loops, i + 1)
            self.calls.append(frame)
            self.local_numbered = {k + 1: v for k, v in enumerate(values)}
            self.named_local = {}
            self.loops = []
            return start + 1
        if kw in ("do", "while", "repeat", "if"):
            self._check_label(i, label, kw, col)
        if kw == "do":
            loops.append(["do", label, i, 0])
            return i + 1
        if kw == "while":
            cond = self._cond(args, kw, col, fns)
            top = loops[-1] if loops else None
            if top is not None and top[1] == label and top[0] == "do":
                if cond:
                    return top[2] + 1
                loops.pop()
                return i + 1
            mine = top is not None and top[1] == label and top[0] == "while"
            if cond:
                if not mine:
                    loops.append(["while", label, i, 0])
                return i + 1
            if mine:
                loops.pop()
            return self._find(label, {"endwhile"}, i + 1, "endwhile") + 1
        if kw == "endwhile":
            top = loops[-1] if loops else None
            if top is None or top[1] != label or top[0] != "while":
                raise self.err(col, f"o{self._label(label)} endwhile without while")
            return top[2]
        if kw == "repeat":
            n = self._cond(args, kw, col, fns)
            count = math.floor(n + 0.5)
            if count <= 0:
                return self._find(label, {"endrepeat"}, i + 1, "endrepeat") + 1
            loops.append(["repeat", label, i, count])
            return i + 1
        if kw == "endrepeat":
            top = loops[-1] if loops else None
            if top is None or top[1] != label or top[0] != "repeat":
                raise self.err(col, f"o{self._label(label)} endrepeat without repeat")
            top[3] -= 1
            if top[3] > 0:
                return top[2] + 1
            loops.pop()
            return i + 1
        if kw == "if":
            if self._cond(args, kw, col, fns):
                return i + 1
            j = i
            while True:
                j = self._find(label, {"elseif", "else", "endif"}, j + 1, "endif")
                ow = self._oword_at(j)
                if ow[1] != "elseif":
                    return j + 1
                saved = (self._line, self._text)
                self._line, self._text = j + 1, self._text_at(j)
                sc = self._scan(j, self._text)
                if sc.oword is None or sc.oword[1] != "elseif":
                    raise self.err(1, "Malformed elseif line")
                cond = self._cond(sc.oword[2], "elseif", sc.oword[3])
                self._line, self._text = saved
                if cond:
                    return j + 1
        if kw in ("elseif", "else"):
            return self._find(label, {"endif"}, i + 1, "endif") + 1
        if kw == "endif":
            return i + 1
        if kw in ("break", "continue"):
            for depth in range(len(loops) - 1, -1, -1):
                if loops[depth][1] == label:
                    break
            else:
                raise self.err(col, f"o{self._label(label)} {kw} outside a loop with that label")
            del loops[depth + 1 :]
            kind, _, start, _ = loops[depth]
            if kind == "while":
                if kw == "continue":
                    return start
                loops.pop()
                return self._find(label, {"endwhile"}, i + 1, "endwhile") + 1
            if kind == "do":
                j = self._find(label, {"while"}, i + 1, "while (end of do loop)")
                if kw == "continue":
                    return j
                loops.pop()
                return j + 1
            # LinuxCNC 2.9 (rs274): break and continue belong to while and do loops only
            raise self.err(
                col, f"o{self._label(label)} {kw}: no matching while/do label (found 'repeat' in line {start + 1})"
            )
        raise self.err(col, f"Unsupported o-word command {kw}")  # pragma: no cover - scanner limits keywords

    def _return(self) -> int:
        frame = self.calls.pop()
        if frame.auto_restore is not None:  # M73 in the sub: its modal state comes back on return
            self._restore_modal(frame.auto_restore)
        if frame.kind == "sub":
            self.local_numbered = frame.saved_numbered
            self.named_local = frame.saved_named
        self.loops = frame.loops
        return frame.ret

    def _find_fanuc(self, num: int) -> int:
        """The line of Fanuc program ``O<num>``: in the program, else in ``<num>.ngc`` on the subroutine path.

        LinuxCNC (``control_back_to``, ``find_ngc_file``) looks for M98 P1234's ``O1234`` in the file, then opens
        ``1234.ngc`` from the subroutine directories and runs from its ``O1234``.
        """
        j = self._scan_fanuc(num, 0)
        if j is None and self.subroutine_path:
            seg = self._load_sub_file(str(num))
            if seg is not None:
                j = self._scan_fanuc(num, seg)
        if j is None:
            raise self.err(1, f"M98: program O{num} not found")
        self.fanuc[num] = j
        return j

    def _scan_fanuc(self, num: int, j: int) -> int | None:
        j = max(j, self._lines_base)  # the lines released hold no O<n> line (see _find)
        while True:
            text = self._get(j)
            if text is None:
                return None
            if "o" in text or "O" in text:
                ow = self._oword_at(j)
                if ow is not None and ow[0] == num and ow[1] is None:
                    return j
            j += 1

    def _check_label(self, i: int, label, kw: str, col: int) -> None:
        """LinuxCNC's "duplicate O-word label": a while, repeat or if label used on two lines of one context.

        LinuxCNC keys control labels by the subroutine they are in (``sub#label``) and records the line where each
        is first executed; a while/repeat/if with that key on another line is an error, except the ``while`` that
        closes a ``do`` (``interp_o_word.cc``, ``convert_control_functions``).
        """
        frame = self.calls[-1] if self.calls else None
        key = ("" if frame is None else frame.label, label)
        seen = self.oword_lines.get(key)
        if seen is None:
            self.oword_lines[key] = (i, kw)
            return
        if seen[0] == i or kw == "do" or (kw == "while" and seen[1] == "do"):
            return
        saved = self._line
        self._line = seen[0] + 1
        where = self._seq_line()
        self._line = saved
        raise self.err(col, f"duplicate O-word label: o{self._label(label)} - defined in line {where}")
