"""Every diagnostic code hitabc emits, with a one-line title. docs/diagnostics.md explains
each with an example and the fix; a test checks the two agree."""

from __future__ import annotations

CODES: dict[str, str] = {
    # syntax
    "E001": "syntax error",
    "E002": "unexpected character",
    "E003": "file is not UTF-8",
    "E004": "file too large",
    "E005": "unsupported language version",
    "E006": "cannot read file",
    # includes
    "E010": "included file not found",
    "E011": "include cycle",
    "E033": "includes nested too deeply",
    # names and shapes
    "E012": "unknown behavior",
    "E013": "unknown feature",
    "E014": "unknown target or parameter",
    "E015": "unknown agent type or controller",
    "E016": "duplicate definition",
    "E017": "wrong number of arguments",
    "E018": "binding names a parameter that does not exist",
    "E019": "group outside the controller",
    "E020": "joint behavior has the wrong number of members",
    "E021": "agent type lacks a primitive the behavior needs",
    "E022": "feature not available here",
    "E023": "cyclic behavior hierarchy",
    "E024": "unknown aggregator",
    "E025": "unknown primitive",
    "E026": "unknown state",
    "E027": "duplicate state",
    "E028": "controller groups not numbered 0, 1, 2, ...",
    "E029": "behavior of the wrong kind here",
    "E030": "condition reads a feature the behavior does not declare",
    "E031": "bad joint requirement",
    "E032": "reserved name",
    "E034": "expression nested too deeply",
    "E035": "a state reads a feature it may not",
    "E036": "bad learner setting",
    # reuse (docs/language.md, Reuse)
    "E045": "bad agent type extension",
    "E046": "bad shared owner list or named member",
    # scenarios (and E044 below)
    "E037": "position, size or count out of range",
    "E038": "unknown marker",
    "E039": "group the scenario's entry does not run",
    # compile
    "E040": "parameter left unbound",
    "E041": "binding of the wrong kind",
    "E042": "parameter conflict in a joint behavior",
    "E043": "unknown behavior to compile or run",
    "E044": "bad scenario line",
    # library files
    "E050": "malformed or unsupported library file",
    # demonstrations
    "E060": "no demonstrations",
    "E061": "bad demonstration header",
    "E062": "demonstrations for an unknown behavior",
    "E063": "demonstration file mixes behaviors",
    "E064": "unknown state in a demonstration",
    "E065": "feature column missing or not declared",
    "E066": "feature value is not a usable number",
    "E067": "bad sample kind",
    "E068": "bad episode, step or agent",
    "E069": "malformed CSV row",
    # running
    "E070": "cannot set up or run the behavior",
    "E071": "bad command-line value",
    # lints
    "W101": "unreachable state",
    "W102": "state with no way out",
    "W103": "unused declaration",
    "W104": "Done never reachable",
}
