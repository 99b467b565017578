#!/usr/bin/env python3
"""The doc test: runs the commands and checks the rule examples of the project's Markdown.

Every fenced code block of README.md, CONTRIBUTING.md, docs/*.md and examples/*/README.md (or
of the files given) must name its language, and the language says what the test does with it:

  ```sh      each command is run (bash, `set -o pipefail`), in the file's temporary directory
  ```rules   the text is a rule file: `rbs rule check` runs on it against an empty rule base
  ```text    output, a diagram or a grammar: not run (as are json, cmake, cpp, python, ...)

A block without a language is an error, so that a new command cannot slip in untested.

An HTML comment on the line just before a block (invisible in the rendered page) changes what
happens to it; its items are separated by ';':

  <!-- doc-test: skip (it trains for 5 minutes) -->   not run; the reason is required
  <!-- doc-test: exit 1 -->                 the block's last command must exit with 1, not 0
        (the commands before it set up, and must succeed)
  <!-- doc-test: expect "needs review" -->  the last command's output must contain this text
        (single quotes work too: expect '"verdict": "accept"')
  <!-- doc-test: db lib.db -->   (rules blocks) checked against this database, which an earlier
        command of the page made, instead of an empty base
  <!-- doc-test: requires build/python/rbs/_rbs*.so -->   skipped (and counted) when the
        build has no such file (a glob; here the Python module, which is optional)
  <!-- doc-test: prelude examples/rules/highway.rules -->
        (rules blocks) checked with `rbs rule check --prelude FILE`: the block uses its defs

Commands run with `set -o pipefail`, so `rbs ... | grep x` fails when rbs does; `| head` can
fail too (SIGPIPE, exit 141) and is best avoided. A command's own line may end in
`# doc-test: exit N` instead of a marker. Commands that start with `make` are never run (they
rebuild the tree the test runs from); they are counted as skipped.

Each Markdown file gets a fresh temporary directory that looks like the source tree (its
top-level entries are symbolic links into it, and `build` links the build directory), so
commands such as `rbs sim replay examples/scenes/merge.json ...` or `build/cli/rbs ...` work,
and whatever they write lands in the temporary directory. The built `rbs` is first on PATH.
All commands of a file run in one bash, in file order, so a command can use what an earlier one
wrote, exported or changed (cd). A command that runs longer than --timeout seconds (default
60) fails: mark its block skip with the reason.

A failure names FILE:LINE of the command and shows its exit status and the end of its output.
Usage:
  doc_commands_test.py --rbs build/cli/rbs --source . --build build [--list] [FILE.md ...]
Exit status: 0 every command passed, 1 some failed, 2 usage or a malformed block.
"""

import argparse
import glob
import os
import re
import select
import shutil
import subprocess
import sys
import tempfile
import time

RUN_LANGS = {"sh", "bash", "shell"}
NOT_RUN_LANGS = {"text", "json", "cmake", "cpp", "c++", "python", "csv", "ini", "diff"}
MARKER = re.compile(r"^\s*<!--\s*doc-test:(.*?)-->\s*$")
FENCE = re.compile(r"^(\s*)(```+)(.*)$")
TRAILING_EXIT = re.compile(r"\s+#\s*doc-test:\s*exit\s+(\d+)\s*$")
HEREDOC = re.compile(r"<<-?\s*(['\"]?)([A-Za-z_][A-Za-z0-9_]*)\1")


class DocError(Exception):
    """A malformed block or marker: FILE:LINE: message."""


class Block:
    def __init__(self, path, line, lang, lines, options):
        self.path = path        # the Markdown file
        self.line = line        # line of the first content line (1-based)
        self.lang = lang
        self.lines = lines      # content lines, indentation of the fence removed
        self.options = options  # dict from the doc-test marker


def split_items(text):
    """Splits at ';' outside parentheses and quotes (double or single)."""
    items, depth, quoted, cur = [], 0, None, ""
    for c in text:
        if c in "\"'" and (quoted is None or quoted == c):
            quoted = c if quoted is None else None
        elif not quoted and c == "(":
            depth += 1
        elif not quoted and c == ")":
            depth -= 1
        if c == ";" and depth == 0 and not quoted:
            items.append(cur)
            cur = ""
        else:
            cur += c
    items.append(cur)
    return [i.strip() for i in items if i.strip()]


def parse_marker(text, where):
    """'skip (why); exit 1; expect "x"' -> {'skip': 'why', 'exit': 1, 'expect': ['x']}."""
    options = {"expect": []}
    for item in split_items(text):
        if item.startswith("skip"):
            m = re.fullmatch(r"skip\s*\((.+)\)", item)
            if not m:
                raise DocError(f"{where}: 'skip' needs a reason in parentheses: skip (why)")
            options["skip"] = m.group(1)
        elif item.startswith("exit"):
            m = re.fullmatch(r"exit\s+(\d+)", item)
            if not m:
                raise DocError(f"{where}: 'exit' needs a number: exit 1")
            options["exit"] = int(m.group(1))
        elif item.startswith("expect"):
            m = re.fullmatch(r"""expect\s+(["'])(.+)\1""", item)
            if not m:
                raise DocError(f'{where}: \'expect\' needs a quoted text: expect "text"')
            options["expect"].append(m.group(2))
        elif item.startswith("db"):
            m = re.fullmatch(r"db\s+(\S+)", item)
            if not m:
                raise DocError(f"{where}: 'db' needs a database file: db lib.db")
            options["db"] = m.group(1)
        elif item.startswith("requires"):
            m = re.fullmatch(r"requires\s+(\S+)", item)
            if not m:
                raise DocError(f"{where}: 'requires' needs a path: requires build/python")
            options["requires"] = m.group(1)
        elif item.startswith("prelude"):
            m = re.fullmatch(r"prelude\s+(\S+)", item)
            if not m:
                raise DocError(f"{where}: 'prelude' needs a file: prelude examples/rules/x.rules")
            options["prelude"] = m.group(1)
        else:
            raise DocError(f"{where}: unknown doc-test item '{item}' (skip (why), exit N, "
                           f'expect "text", prelude FILE)')
    return options


def extract_blocks(path, display):
    """The fenced blocks of a Markdown file, with the options of the marker before each."""
    with open(path, encoding="utf-8") as f:
        lines = f.read().split("\n")
    blocks = []
    i = 0
    pending = None  # (options, line) of a marker waiting for its block
    while i < len(lines):
        m = FENCE.match(lines[i])
        marker = MARKER.match(lines[i])
        if marker:
            pending = (parse_marker(marker.group(1), f"{display}:{i + 1}"), i + 1)
            i += 1
            continue
        if not m:
            if lines[i].strip() and pending:
                raise DocError(f"{display}:{pending[1]}: a doc-test marker must be on the line "
                               f"just before a fenced block")
            i += 1
            continue
        indent, fence, info = m.group(1), m.group(2), m.group(3).strip()
        start = i + 1
        body = []
        i += 1
        while i < len(lines) and not lines[i].strip().startswith(fence):
            line = lines[i]
            body.append(line[len(indent):] if line.startswith(indent) else line.lstrip())
            i += 1
        if i >= len(lines):
            raise DocError(f"{display}:{start}: the fenced block is not closed")
        i += 1
        lang = info.split()[0].lower() if info else ""
        if not lang:
            raise DocError(f"{display}:{start}: a fenced block without a language: write ```sh "
                           f"for commands the doc test runs, ```rules for a rule file it checks, "
                           f"```text for output (see tests/doc_commands_test.py)")
        if lang not in RUN_LANGS | NOT_RUN_LANGS | {"rules"}:
            raise DocError(f"{display}:{start}: unknown block language '{lang}' (sh, rules, "
                           f"text, {', '.join(sorted(NOT_RUN_LANGS - {'text'}))})")
        options = pending[0] if pending else {"expect": []}
        pending = None
        blocks.append(Block(display, start + 1, lang, body, options))
    return blocks


def split_commands(block):
    """An sh block's commands: (line, text, expected exit or None); continuation lines
    (a trailing backslash, |, && or ||) and here-documents belong to their command."""
    out = []
    lines = block.lines
    i = 0
    while i < len(lines):
        text = lines[i]
        if not text.strip() or text.strip().startswith("#"):
            i += 1
            continue
        first = i
        expected = None
        m = TRAILING_EXIT.search(text)
        if m:
            expected = int(m.group(1))
            text = text[:m.start()]
        command = [text]
        while re.search(r"(\\|\||&&)\s*$", strip_comment(command[-1])) and i + 1 < len(lines):
            i += 1
            command.append(lines[i])
        for line in list(command):
            h = HEREDOC.search(strip_comment(line))
            if h:
                word = h.group(2)
                while i + 1 < len(lines):
                    i += 1
                    command.append(lines[i])
                    if lines[i].strip() == word:
                        break
        out.append((block.line + first, "\n".join(command), expected))
        i += 1
    return out


def strip_comment(line):
    """The line without a trailing ' # comment' (quotes are not parsed: docs keep it simple)."""
    m = re.search(r"(^|\s)#", line)
    return line[:m.start()] if m else line


def make_workdir(source, build, root):
    """A directory that looks like the source tree: links to its entries, build -> the build."""
    work = tempfile.mkdtemp(prefix="doc-", dir=root)
    for entry in os.listdir(source):
        if entry.startswith(".") or entry in ("build",) or entry.startswith("build-"):
            continue
        os.symlink(os.path.join(source, entry), os.path.join(work, entry))
    os.symlink(build, os.path.join(work, "build"))
    return work


class Runner:
    def __init__(self, args):
        self.args = args
        self.ran = 0
        self.skipped = {}   # reason -> count
        self.failures = []
        self.shell = None  # (process, status pipe, its number in the shell) of the file's bash

    def skip(self, reason, n=1):
        self.skipped[reason] = self.skipped.get(reason, 0) + n

    def run_file(self, path, display):
        blocks = extract_blocks(path, display)
        work = None
        for block in blocks:
            if block.lang not in RUN_LANGS and block.lang != "rules":
                continue
            if block.lang == "rules":
                commands = [(block.line, None, None)]
            else:
                commands = split_commands(block)
            if "skip" in block.options:
                self.skip(block.options["skip"], len(commands))
                if self.args.list:
                    print(f"{display}:{block.line}: skip ({block.options['skip']})")
                continue
            needed = block.options.get("requires")
            if needed and not glob.glob(os.path.join(self.args.source_view, needed)):
                self.skip(f"needs {needed}, which this build does not have", len(commands))
                if self.args.list:
                    print(f"{display}:{block.line}: skip (needs {needed})")
                continue
            if work is None and not self.args.list:
                work = make_workdir(self.args.source, self.args.build, self.args.tmp)
            for k, (line, text, expected) in enumerate(commands):
                last = k == len(commands) - 1
                if block.lang == "rules":
                    text = self.rules_command(block, work)
                elif re.match(r"\s*make(\s|$)", text):
                    self.skip("a make target (it rebuilds the tree)")
                    if self.args.list:
                        print(f"{display}:{line}: skip (make)")
                    continue
                # The block's `exit` and `expect` are about its last command; the ones before it
                # set up (write a file, train a run) and must succeed.
                want = expected if expected is not None else (
                    block.options.get("exit", 0) if last else 0)
                expect = block.options["expect"] if last else []
                if self.args.list:
                    print(f"{display}:{line}: run (exit {want}) {text.splitlines()[0]}")
                    self.ran += 1
                    continue
                self.run_command(display, line, text, want, expect, work)
        self.stop_shell()

    def rules_command(self, block, work):
        if work is None:  # --list
            return "rbs rule check <block>"
        name = f"doc-{os.path.basename(block.path).replace('.md', '')}-{block.line}.rules"
        with open(os.path.join(work, name), "w", encoding="utf-8") as f:
            f.write("\n".join(block.lines) + "\n")
        prelude = block.options.get("prelude")
        extra = f" --prelude {prelude}" if prelude else ""
        # By default no database: the rules are checked against an empty base. `db FILE`: one
        # an earlier command of the page made. rbs rule check writes nothing either way.
        db = block.options.get("db", "doc-empty.db")
        return f"rbs rule check --db {db}{extra} {name}"

    def start_shell(self, work):
        """One bash per Markdown file, fed command by command on its stdin, so that `export`,
        `cd` and variables carry from one command to the next, as in a terminal."""
        r, w = os.pipe()
        env = dict(os.environ)
        env["PATH"] = os.path.dirname(self.args.rbs) + os.pathsep + env["PATH"]
        proc = subprocess.Popen(["bash", "--noprofile", "--norc"], cwd=work, env=env,
                                pass_fds=(w,), stdin=subprocess.PIPE, stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL, start_new_session=True)
        os.close(w)
        proc.stdin.write(b"set -o pipefail\n")
        self.shell = (proc, r, w)  # w: the status pipe's number in the shell (pass_fds)

    def stop_shell(self):
        if self.shell is None:
            return
        proc, r, _ = self.shell
        try:
            os.killpg(proc.pid, 9)
        except ProcessLookupError:
            pass
        proc.wait()
        os.close(r)
        self.shell = None

    def run_command(self, display, line, text, want, expect, work):
        self.ran += 1
        out_path = os.path.join(work, f".doc-out-{line}")
        if self.shell is None:
            self.start_shell(work)
        proc, r, w = self.shell
        # The command's output goes to a file, its stdin is /dev/null (never the shell's script),
        # and its status to the status pipe.
        script = f"{{\n{text}\n}} >{out_path} 2>&1 </dev/null\necho \"$?\" >&{w}\n"
        start = time.monotonic()
        status, timed_out = None, False
        try:
            proc.stdin.write(script.encode())
            proc.stdin.flush()
        except BrokenPipeError:
            pass
        ready, _, _ = select.select([r], [], [], self.args.timeout)
        if ready:
            data = os.read(r, 64).decode().strip()
            status = int(data) if data.isdigit() else None
        else:
            timed_out = True
        elapsed = time.monotonic() - start
        if timed_out or status is None:  # the shell is gone or stuck: the next one is fresh
            self.stop_shell()
        output = ""
        if os.path.exists(out_path):
            with open(out_path, encoding="utf-8", errors="replace") as f:
                output = f.read()
        problem = None
        if timed_out:
            problem = (f"ran longer than {self.args.timeout:.0f} s: mark its block "
                       f"<!-- doc-test: skip (why) -->")
        elif status is None:
            problem = "the shell exited before the command's status was known (an 'exit'?)"
        elif status != want:
            problem = f"exit status {status}, expected {want}"
        else:
            missing = [e for e in expect if e not in output]
            if missing:
                problem = f"its output lacks \"{missing[0]}\""
        if self.args.verbose or problem:
            print(f"{display}:{line}: {'FAIL' if problem else 'ok'} ({elapsed:.1f} s) "
                  f"{text.splitlines()[0]}", flush=True)
        if problem:
            tail = "\n".join(output.rstrip("\n").split("\n")[-25:])
            print(f"  {problem}\n  output (last lines):\n" +
                  "".join(f"    | {x}\n" for x in tail.split("\n")), flush=True)
            self.failures.append(f"{display}:{line}: {problem}")


SELF_TEST_DOC = """# A page for the self-test

```sh
export GREETING=hello
cd sub 2>/dev/null || mkdir sub
test "$GREETING" = hello      # state carries from one command to the next
false
rbs --version | grep -q rbs
```

<!-- doc-test: exit 2 -->
```sh
rbs --version >/dev/null
rbs rule check no-such-file.rules
```

<!-- doc-test: exit 2 -->
```sh
rbs rule check no-such-file.rules
rbs --version
```

<!-- doc-test: expect "not in the output" -->
```sh
echo something else
```

<!-- doc-test: skip (the self-test's skipped block) -->
```sh
false
```

```sh
sleep 30
```

```rules
rule ok.one: forbid faster when ego.vx > 30
```

<!-- doc-test: exit 1; expect "vacuous" -->
```rules
rule bad.vacuous: forbid faster when ego.vx > 30 and ego.vx < 20
```

```rules
rule bad.unknown: forbid faster when lon(v) > 3
```

```sh
make demo
```

<!-- doc-test: requires no/such/file -->
```sh
false
```

<!-- doc-test: prelude examples/rules/highway.rules; exit 1; expect "why: redundant" -->
```rules
rule ok.two: forbid faster when exists v in vehicles: same_lane(v) and ahead(v)
rule ok.three: forbid faster when exists v in vehicles: same_lane(v) and ahead(v) and gap(v) < 3
```
"""

# FILE:LINE of each failure the self-test page must produce, and nothing else.
SELF_TEST_FAILURES = ["self.md:7: exit status 1, expected 0",
                      "self.md:19: exit status 2, expected 0",
                      "self.md:20: exit status 0, expected 2",
                      "self.md:25: its output lacks \"not in the output\"",
                      "self.md:34: ran longer than 3 s: mark its block "
                      "<!-- doc-test: skip (why) -->",
                      "self.md:47: exit status 2, expected 0"]


def self_test(args):
    """Runs the page above and checks that exactly the expected failures are reported."""
    page_dir = tempfile.mkdtemp(prefix="rbs-doc-self-")
    try:
        with open(os.path.join(page_dir, "self.md"), "w", encoding="utf-8") as f:
            f.write(SELF_TEST_DOC)
        args.timeout = 3.0
        runner = Runner(args)
        runner.run_file(os.path.join(page_dir, "self.md"), "self.md")
        # An unlabeled block is refused.
        with open(os.path.join(page_dir, "bare.md"), "w", encoding="utf-8") as f:
            f.write("text\n\n```\nrbs --version\n```\n")
        try:
            extract_blocks(os.path.join(page_dir, "bare.md"), "bare.md")
            bad = "an unlabeled block was accepted"
        except DocError as e:
            expected = "bare.md:3: a fenced block without a language"
            bad = "" if str(e).startswith(expected) else str(e)
    finally:
        shutil.rmtree(page_dir, ignore_errors=True)
    skipped = {"the self-test's skipped block": 1, "a make target (it rebuilds the tree)": 1,
               "needs no/such/file, which this build does not have": 1}
    ok = runner.failures == SELF_TEST_FAILURES and runner.ran == 15 and not bad and \
        runner.skipped == skipped
    print("self-test:", "ok" if ok else "FAILED")
    if not ok:
        print(f"  failures: {runner.failures}\n  expected: {SELF_TEST_FAILURES}\n"
              f"  ran {runner.ran} (expected 15), skipped {runner.skipped}, {bad}")
    return 0 if ok else 1


def default_files(source):
    """README.md, CONTRIBUTING.md, docs/*.md and examples/*/README.md."""
    files = [f for f in ("README.md", "CONTRIBUTING.md") if os.path.exists(os.path.join(source, f))]
    files += sorted(glob.glob("docs/*.md", root_dir=source))
    files += sorted(glob.glob("examples/*/README.md", root_dir=source))
    return files


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--rbs", required=True, help="the built rbs binary")
    p.add_argument("--source", required=True, help="the source tree")
    p.add_argument("--build", required=True, help="the build directory")
    p.add_argument("--tmp", default=None, help="where the temporary directories go")
    p.add_argument("--timeout", type=float, default=60.0, help="seconds per command")
    p.add_argument("--list", action="store_true", help="print what would run; run nothing")
    p.add_argument("--keep", action="store_true", help="keep the temporary directories")
    p.add_argument("--verbose", action="store_true", help="a line for every command")
    p.add_argument("--self-test", action="store_true",
                   help="check the test itself on a page with known failures")
    p.add_argument("files", nargs="*", help="Markdown files, relative to --source (default: "
                   "README.md, CONTRIBUTING.md, docs/*.md, examples/*/README.md)")
    args = p.parse_args()
    args.source = os.path.abspath(args.source)
    args.build = os.path.abspath(args.build)
    args.rbs = os.path.abspath(args.rbs)
    files = args.files or default_files(args.source)
    if args.tmp:
        os.makedirs(args.tmp, exist_ok=True)
    root = tempfile.mkdtemp(prefix="rbs-doc-test-", dir=args.tmp)
    args.tmp = root
    args.source_view = make_workdir(args.source, args.build, root)  # for 'requires'
    if args.self_test:
        try:
            return self_test(args)
        finally:
            shutil.rmtree(root, ignore_errors=True)
    runner = Runner(args)
    started = time.monotonic()
    try:
        for f in files:
            path = f if os.path.isabs(f) else os.path.join(args.source, f)
            runner.run_file(path, os.path.relpath(path, args.source))
    except DocError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    finally:
        if not args.keep:
            shutil.rmtree(root, ignore_errors=True)
        else:
            print(f"kept {root}")
    skipped = sum(runner.skipped.values())
    print(f"doc test: {runner.ran} commands {'listed' if args.list else 'run'}, {skipped} "
          f"skipped, {len(runner.failures)} failed, {time.monotonic() - started:.0f} s")
    for reason, n in sorted(runner.skipped.items()):
        print(f"  skipped {n}: {reason}")
    for failure in runner.failures:
        print(f"FAILED {failure}")
    return 1 if runner.failures else 0


if __name__ == "__main__":
    sys.exit(main())
