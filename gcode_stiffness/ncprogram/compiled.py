"""Compiled lines: a line that loops and subroutines run again is turned into a closure once.

A mixin of :class:`~gcode_stiffness.ncprogram.interpreter.Interpreter`: it uses the interpreter's state
(``self``) and is not meant to be used alone.

The first time such a line runs (a line with parameters, expressions or an o-word, inside a loop or a call, or
an o-word line), its scanned form is compiled: every ``[ ]`` expression becomes a closure
(:func:`gcode_stiffness.ncprogram.expressions.compile_expression`), constant parameter numbers become direct
dictionary reads, and the line's work (evaluate the words, then the assignments, apply them, run the words or
the o-word) becomes one function. It does exactly what :meth:`Interpreter._exec_dynamic` does, in the same order,
with the same errors; lines it cannot do that for (comments, ``%``, ``/``, read-only or system parameters as
targets) are not compiled and keep the general path.
"""

from __future__ import annotations

from gcode_stiffness.ncprogram.blocks import Word
from gcode_stiffness.ncprogram.expressions import ExprError, compile_expression
from gcode_stiffness.ncprogram.modal import _HOT_LETTERS


class CompiledMixin:
    """Lines compiled to closures on their first run (:attr:`compiled`, keyed by line index)."""

    def _fast_numbered(self, value: float, column: int):
        """A reader of parameter ``#value`` for a constant number, or None (then ``get_numbered`` decides)."""
        k = round(value)
        if abs(value - k) > 1e-6 or not 1 <= k <= 5160:
            return None  # out of range (an error, raised by get_numbered) or a system parameter with a mirror
        get = self.numbered.get
        if k > 30:
            return lambda: get(k, 0.0)

        def local_or_global() -> float:
            local = self.local_numbered
            if local is not None:
                return local.get(k, 0.0)
            return get(k, 0.0)

        return local_or_global

    def _compile_expr(self, node):
        return compile_expression(node, self, self._fast_numbered)

    def _compile_line(self, i: int, sc):
        """The closure for line ``i`` (scanned as ``sc``), or None when it keeps the general path."""
        if sc.comments or sc.block_delete or sc.percent or not self.seen_content:
            return None
        text = self._text_at(i)
        line = i + 1
        if sc.oword is not None:
            return self._compile_oword(text, line, sc.oword)
        words = []
        for letter, value, col, spelled in sc.words:
            fn = None if spelled is not None else self._compile_expr(value)
            words.append((letter, value, col, fn))
        assigns = []
        for target, node, col in sc.assigns:
            value_fn = self._compile_expr(node)
            if target[0] == "named":
                assigns.append(("named", target[1], None, value_fn, col))
                continue
            index = target[1]
            if index[0] == "const":
                k = round(index[1])
                if abs(index[1] - k) <= 1e-6 and 1 <= k < 5000:
                    assigns.append(("plain", k, None, value_fn, col))
                    continue
            assigns.append(("numbered", None, self._compile_expr(index), value_fn, col))
        letters = [w[0] for w in words]
        hot = bool(words) and len(set(letters)) == len(letters) and set(letters) <= _HOT_LETTERS
        slots = {c: letters.index(c) if c in letters else None for c in "XYZGF"}

        def run(i: int) -> int:
            self._line = line
            self._text = text
            try:
                values = [fn() if fn is not None else value for _, value, _, fn in words]
                pending = []
                for kind, key, index_fn, value_fn, col in assigns:
                    v = value_fn()
                    pending.append((kind, key if index_fn is None else index_fn(), v, col))
            except ExprError as exc:
                raise self.err(exc.column, exc.reason) from None
            except RecursionError:  # pragma: no cover - compiled closures nest as deep as the expression
                raise self.err(1, "Expression too deeply nested") from None
            for kind, key, v, col in pending:
                if kind == "plain":
                    local = self.local_numbered
                    if key <= 30 and local is not None:
                        local[key] = v
                    else:
                        self.numbered[key] = v
                elif kind == "named":
                    self._assign_named(key, v, col)
                else:
                    if key >= 5000 and self._sbuf:  # system parameters may be offsets the streak was computed with
                        self._materialize()
                    try:
                        self.set_numbered(key, v, col)
                    except ExprError as exc:
                        raise self.err(exc.column, exc.reason) from None
            if not words:
                return i + 1
            if hot:
                vx, vy, vz, vg, vf = (None if slots[c] is None else values[slots[c]] for c in "XYZGF")
                if self._hot_values(vx, vy, vz, vg, vf, line):
                    return i + 1
            return self._exec_words(i, tuple(Word(w[0], v, w[2]) for w, v in zip(words, values, strict=True)))

        return run

    def _assign_named(self, key: str, value: float, col: int) -> None:
        """``#<name> = value`` as :meth:`_exec_dynamic` does it (global ``_`` names, read-only predefined ones)."""
        if key.startswith("_"):
            if key.startswith("_ini[") or (key not in self.named_global and self._predefined(key) is not None):
                raise self.err(col, f"Cannot assign to read-only parameter #<{key}>")
            self.named_global[key] = value
        else:
            self.named_local[key] = value

    def _compile_oword(self, text: str, line: int, oword):
        label, _kw, args, _col = oword
        fns = [self._compile_expr(a) for a in args]
        label_fn = self._compile_expr(label[1]) if isinstance(label, tuple) else None

        def run(i: int) -> int:
            self._line = line
            self._text = text
            return self._exec_oword(i, oword, fns, label_fn)

        return run
