"""report/index.html (robust_hsv.reporting.html): written by compare, and loaded in a real browser.

The browser test starts headless Chromium (Debian's ``chromium``; .ci/run installs it where it is missing) and
drives it over the DevTools protocol on a pipe (``--remote-debugging-pipe``: JSON messages ending in a NUL byte
on file descriptors 3 and 4), so no driver or websocket package is needed. It skips, saying why, only where no
Chromium is installed.
"""

import contextlib
import io
import json
import os
import select
import shutil
import subprocess
import sys
import tempfile
import time
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest

from robust_hsv.cli import main

RUN_DESIGNS = ("lqr_m6", "tuned_notch")

#: Chromium's flags: headless, and nothing that reaches for the network on its own (on a closed network the
#: background services' connections are refused, and the browser waits on them)
CHROMIUM_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-extensions",
    "--disable-default-apps",
    "--mute-audio",
    "--hide-scrollbars",
)


_TRAMPOLINE = (
    "import os, sys; r, w = int(sys.argv[1]), int(sys.argv[2]); os.dup2(r, 3); os.dup2(w, 4); "
    "os.close(r); os.close(w); os.execv(sys.argv[3], sys.argv[3:])"
)


def chromium_path():
    """The Chromium executable on PATH (Debian's ``chromium``), or None."""
    return next((p for p in map(shutil.which, ("chromium", "chromium-browser", "google-chrome")) if p), None)


class Chromium:
    """Headless Chromium driven over the DevTools protocol on a pipe; one page (tab) per instance.

    ``call(method, **params)`` sends one command to the page and returns its result; events that arrive
    meanwhile are kept in :attr:`events` (method, params).
    """

    def __init__(self, exe, *, width=1280, height=900, timeout_s=30.0):
        self.timeout_s = timeout_s
        self.size = (width, height)
        self.profile = tempfile.mkdtemp(prefix="robust-hsv-chromium-")
        to_child_r, self._to_child = os.pipe()
        self._from_child, from_child_w = os.pipe()
        # the child's ends moved above 4, so that putting them on 3 and 4 overwrites neither
        to_child_r, from_child_w = (self._above_4(fd) for fd in (to_child_r, from_child_w))
        # the protocol pipe is the child's fds 3 (it reads) and 4 (it writes): a Python trampoline puts them there
        # and execs Chromium (no preexec_fn, which is unsafe in a process with threads; sh takes one-digit fds only)
        cmd = [
            sys.executable,
            "-c",
            _TRAMPOLINE,
            str(to_child_r),
            str(from_child_w),
            exe,
            *CHROMIUM_FLAGS,
            f"--user-data-dir={self.profile}",
            f"--window-size={width},{height}",
            "--remote-debugging-pipe",
            "about:blank",
        ]
        self._log = tempfile.TemporaryFile()  # a file, not a pipe: a chatty browser never blocks on it
        self.proc = subprocess.Popen(
            cmd, pass_fds=(to_child_r, from_child_w), stdin=subprocess.DEVNULL, stdout=self._log, stderr=self._log
        )
        os.close(to_child_r)
        os.close(from_child_w)
        self._buf = b""
        self._id = 0
        self.events = []
        self.session = None
        targets = self.call("Target.getTargets", _session=False)["targetInfos"]
        page = next(t for t in targets if t["type"] == "page")
        self.session = self.call("Target.attachToTarget", targetId=page["targetId"], flatten=True, _session=False)[
            "sessionId"
        ]

    @staticmethod
    def _above_4(fd):
        import fcntl

        new = fcntl.fcntl(fd, fcntl.F_DUPFD_CLOEXEC, 10)
        os.close(fd)
        return new

    def _read(self, deadline):
        while b"\0" not in self._buf:
            left = deadline - time.monotonic()
            if left <= 0 or not select.select([self._from_child], [], [], left)[0]:
                raise TimeoutError(f"Chromium did not answer within {self.timeout_s} s")
            chunk = os.read(self._from_child, 1 << 20)
            if not chunk:
                self._log.seek(0)
                err = self._log.read().decode(errors="replace")
                raise RuntimeError(f"Chromium closed the DevTools pipe (exit {self.proc.poll()}): {err[-2000:]}")
            self._buf += chunk
        msg, self._buf = self._buf.split(b"\0", 1)
        return json.loads(msg)

    def call(self, method, _session=True, **params):
        self._id += 1
        msg = {"id": self._id, "method": method, "params": params}
        if _session:
            msg["sessionId"] = self.session
        os.write(self._to_child, json.dumps(msg).encode() + b"\0")
        deadline = time.monotonic() + self.timeout_s
        while True:
            m = self._read(deadline)
            if m.get("id") == self._id:
                if "error" in m:
                    raise RuntimeError(f"{method}: {m['error']}")
                return m.get("result", {})
            if "method" in m:
                self.events.append((m["method"], m.get("params", {})))

    def wait_for(self, event):
        """Wait until ``event`` arrives (or has arrived); returns its params."""
        deadline = time.monotonic() + self.timeout_s
        while True:
            hit = next((p for e, p in self.events if e == event), None)
            if hit is not None:
                return hit
            m = self._read(deadline)
            if "method" in m:
                self.events.append((m["method"], m.get("params", {})))

    def evaluate(self, expression):
        """The value of a JavaScript expression in the page (a promise is awaited); its exception raises."""
        r = self.call("Runtime.evaluate", expression=expression, returnByValue=True, awaitPromise=True)
        if "exceptionDetails" in r:
            raise RuntimeError(f"{expression[:80]}...: {r['exceptionDetails']}")
        return r["result"].get("value")

    def open(self, url):
        for domain in ("Page", "Runtime", "Network"):
            self.call(f"{domain}.enable")
        w, h = self.size  # the viewport itself (the window size includes the browser's frame)
        self.call("Emulation.setDeviceMetricsOverride", width=w, height=h, deviceScaleFactor=1, mobile=False)
        self.call("Page.navigate", url=url)
        self.wait_for("Page.loadEventFired")

    def screenshot(self, path, *, full_page=False):
        """A PNG of the viewport (or of the whole page) written to ``path``."""
        params = {"format": "png"}
        if full_page:
            size = self.call("Page.getLayoutMetrics")["cssContentSize"]
            params.update(
                captureBeyondViewport=True,
                clip={"x": 0, "y": 0, "width": size["width"], "height": size["height"], "scale": 1},
            )
        import base64

        Path(path).write_bytes(base64.b64decode(self.call("Page.captureScreenshot", **params)["data"]))
        return Path(path)

    def close(self):
        with contextlib.suppress(Exception):
            self.call("Browser.close", _session=False)
        with contextlib.suppress(subprocess.TimeoutExpired):
            self.proc.wait(timeout=10)
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()
        self._log.close()
        for fd in (self._to_child, self._from_child):
            with contextlib.suppress(OSError):
                os.close(fd)
        shutil.rmtree(self.profile, ignore_errors=True)


@pytest.fixture(scope="module")
def compare_run(tmp_path_factory):
    """The command line's own run: two reference designs (a state feedback and a sensor design) on the Mach 10
    members at alpha0 -1 and 3 deg, figures included, robust margins left out (their bars are checked on the
    reference run below: they take a minute here)."""
    out = tmp_path_factory.mktemp("html") / "report"
    so, se = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(so), contextlib.redirect_stderr(se):
        rc = main(
            [
                "compare",
                "--designs",
                ",".join(RUN_DESIGNS),
                "--machs",
                "10",
                "--alpha0s",
                "-1,3",
                "--no-robust",
                "--out",
                str(out),
            ]
        )
    assert rc == 0, se.getvalue()[-2000:]
    return out


class _Parse(HTMLParser):
    """Every start tag with its attributes, and whether the end tags match the start tags (void elements aside)."""

    VOID = {"meta", "img", "br", "hr", "input", "link", "col", "area", "base", "source", "wbr"}

    def __init__(self):
        super().__init__()
        self.tags, self.stack, self.errors = [], [], []

    def handle_starttag(self, tag, attrs):
        self.tags.append((tag, dict(attrs)))
        if tag not in self.VOID:
            self.stack.append(tag)

    def handle_endtag(self, tag):
        if not self.stack or self.stack[-1] != tag:
            self.errors.append(f"</{tag}> closes {self.stack[-1] if self.stack else 'nothing'}")
        else:
            self.stack.pop()


def _parse(text):
    p = _Parse()
    p.feed(text)
    p.close()
    assert not p.errors and not p.stack, (p.errors[:5], p.stack)
    return p.tags


def test_compare_writes_one_self_contained_page(compare_run):
    """index.html is in the report and its manifest; every figure compare wrote is in it once, as a data: URI;
    nothing in it points outside the file; every design has its section and its summary row."""
    page = (compare_run / "index.html").read_text(encoding="utf-8")
    tags = _parse(page)
    manifest = json.loads((compare_run / "manifest.json").read_text())
    assert "index.html" in manifest["files"]
    srcs = [a["src"] for t, a in tags if t == "img"]
    assert all(s.startswith("data:image/png;base64,") for s in srcs)
    pngs = sorted(p.name for p in compare_run.glob("*.png"))
    assert sorted(a["data-name"] for t, a in tags if t == "img") == pngs and len(pngs) == 3 * len(RUN_DESIGNS) + 2
    refs = [v for _, a in tags for k, v in a.items() if k in ("src", "href") and v]
    assert all(v.startswith(("data:", "#")) for v in refs), [v[:60] for v in refs if not v.startswith(("data:", "#"))]
    assert [a["data-design"] for t, a in tags if t == "section" and "data-design" in a] == list(RUN_DESIGNS)
    assert [a["data-design"] for t, a in tags if t == "tr" and "data-design" in a] == list(RUN_DESIGNS)
    for d in manifest["designs"]:  # each section wears the level its verdict has
        section = next(a for t, a in tags if t == "section" and a.get("data-design") == d["name"])
        assert d["verdict"].split(":")[0].lower() in section["class"].split()


def test_each_figure_is_embedded_with_a_palette_smaller_than_its_file_and_close_to_it(compare_run):
    """The page carries each figure re-encoded with at most PALETTE_COLOURS colours: the same width and height as
    the PNG file beside it, fewer bytes (together under half the files'), and the same picture to the eye: the
    mean difference per channel under 1 % of full scale and 99 % of pixels within 10 % (measured on these runs:
    0.1-0.3 % and above 99.8 %)."""
    import base64
    import io

    from PIL import Image

    from robust_hsv.reporting.html import PALETTE_COLOURS

    tags = _parse((compare_run / "index.html").read_text(encoding="utf-8"))
    embedded = total = 0
    for _, a in (ta for ta in tags if ta[0] == "img"):
        data = base64.b64decode(a["src"].split(",", 1)[1])
        original = (compare_run / a["data-name"]).read_bytes()
        embedded, total = embedded + len(data), total + len(original)
        with Image.open(io.BytesIO(data)) as im, Image.open(io.BytesIO(original)) as ref:
            assert im.size == ref.size
            assert im.mode == "P" and len(im.getcolors(maxcolors=256)) <= PALETTE_COLOURS
            diff = np.abs(np.asarray(im.convert("RGB"), float) - np.asarray(ref.convert("RGB"), float)) / 255.0
        assert diff.mean() < 0.01 and np.mean(diff.max(axis=-1) <= 0.1) >= 0.99, a["data-name"]
    assert embedded < 0.5 * total, (embedded, total)


@pytest.mark.skipif(
    chromium_path() is None,
    reason="no Chromium on PATH (Debian: apt-get install chromium; .ci/run installs it where apt-get is there)",
)
def test_the_page_in_headless_chromium(compare_run, tmp_path):
    """Loaded from the folder (file://) in headless Chromium: every image decoded (naturalWidth > 0), every
    design's section and summary row there, no script error, no request but the file and its data: URIs,
    the table sorted by a click, and a screenshot that is not blank."""
    page = compare_run / "index.html"
    b = Chromium(chromium_path())
    try:
        b.open(page.as_uri())
        got = b.evaluate("""({
            images: Array.from(document.images).map(i => ({name: i.dataset.name, complete: i.complete,
                                                           w: i.naturalWidth, h: i.naturalHeight})),
            sections: Array.from(document.querySelectorAll("section[data-design]")).map(s => s.dataset.design),
            rows: Array.from(document.querySelectorAll("#summary-table tbody tr")).map(r => r.dataset.design),
            height: document.documentElement.scrollHeight})""")
        # the delay margin column, clicked twice: ascending, then descending
        col = b.evaluate(
            "Array.from(document.querySelectorAll('#summary-table thead th'))"
            ".findIndex(th => th.textContent.trim().startsWith('delay'))"
        )
        assert col > 1
        order = (
            "Array.from(document.querySelectorAll('#summary-table tbody tr')).map(r => "
            f"parseFloat(r.cells[{col}].textContent))"
        )
        b.evaluate(f"document.querySelectorAll('#summary-table thead th')[{col}].click()")
        up = b.evaluate(order)
        b.evaluate(f"document.querySelectorAll('#summary-table thead th')[{col}].click()")
        down = b.evaluate(order)
        shot = b.screenshot(tmp_path / "index.png")
        events = list(b.events)
    finally:
        b.close()
    pngs = sorted(p.name for p in compare_run.glob("*.png"))
    assert sorted(i["name"] for i in got["images"]) == pngs
    bad = [i for i in got["images"] if not (i["complete"] and i["w"] > 0 and i["h"] > 0)]
    assert not bad, bad
    assert got["sections"] == list(RUN_DESIGNS) and got["rows"] == list(RUN_DESIGNS)
    assert got["height"] > 3000  # the figures laid out at their size, not collapsed
    assert up == sorted(up) and down == sorted(up, reverse=True) and len(set(up)) == len(RUN_DESIGNS)
    errors = [p for e, p in events if e in ("Runtime.exceptionThrown",)]
    errors += [p for e, p in events if e == "Runtime.consoleAPICalled" and p.get("type") == "error"]
    assert not errors, errors
    urls = [p["request"]["url"] for e, p in events if e == "Network.requestWillBeSent"]
    assert urls and all(u.startswith(("file:", "data:")) for u in urls), [u[:80] for u in urls]
    import matplotlib.image

    img = matplotlib.image.imread(shot)  # RGBA floats in [0, 1]
    assert img.shape[:2] == (900, 1280)
    grey = img[..., :3].mean(axis=2)
    # not blank: the pixels vary, and a good share of them is not the page's background
    assert grey.std() > 0.05 and np.mean(np.abs(grey - np.median(grey)) > 0.1) > 0.02, (grey.std(),)


def test_without_figures_the_page_has_no_image_and_every_section(tmp_path):
    """compare --no-figures still writes index.html: the table and the design's section, no image."""
    out = tmp_path / "report"
    so, se = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(so), contextlib.redirect_stderr(se):
        rc = main(
            [
                "compare",
                "--designs",
                "lqr_m6",
                "--machs",
                "6",
                "--alpha0s",
                "-1",
                "--no-robust",
                "--no-figures",
                "--out",
                str(out),
            ]
        )
    assert rc == 0, se.getvalue()[-2000:]
    page = (out / "index.html").read_text(encoding="utf-8")
    tags = _parse(page)
    assert not [a for t, a in tags if t == "img"] and not list(out.glob("*.png"))
    assert [a["data-design"] for t, a in tags if t == "section" and "data-design" in a] == ["lqr_m6"]
    assert [a["data-design"] for t, a in tags if t == "tr" and "data-design" in a] == ["lqr_m6"]
    assert "no figures in this run" in page and 'class="kbars"' not in page  # no robust margins asked for: no bars


@pytest.fixture(scope="module")
def lqr_report():
    """lqr_m6 judged on its design point alone (Mach 6, alpha0 -1 deg), robust margins left out: a report with
    findings (its elastic modes 1 and 2 are neither gain- nor phase-stabilized there)."""
    import robust_hsv as rh
    from robust_hsv.synthesis.specs import load_spec, synthesize

    from conftest import DESIGNS as SPECS

    fam = rh.family(machs=[6], alpha0s=[-1])
    return rh.validate(synthesize(load_spec(SPECS / "lqr_m6.toml"), fam), fam, robust=False)


def test_every_finding_is_listed_with_its_fields_most_binding_first(lqr_report):
    """The design's section lists every finding of its verdict, in the summary's order (most binding first), each
    with its text and every field of the record that holds something."""
    import dataclasses
    import html
    import math

    from robust_hsv.reporting.html import render_html
    from robust_hsv.reporting.summary import summary_rows

    findings = summary_rows([lqr_report])[0]["findings"]
    assert len(findings) >= 2 and set(findings) == set(lqr_report.judgement.findings)
    page = render_html([lqr_report])
    at = [page.index(f"</span> {html.escape(f.text)}") for f in findings]
    assert at == sorted(at)
    for f, start, end in zip(findings, at, at[1:] + [page.index("</ol>", at[-1])]):
        item = page[start:end]
        for fld in dataclasses.fields(f):
            v = getattr(f, fld.name)
            if (
                fld.name in ("text", "severity", "design")
                or v in (None, "")
                or (isinstance(v, float) and math.isnan(v))
            ):
                continue
            shown = f"{v:.6g}" if isinstance(v, float) else str(v)
            assert f"<i>{fld.name}</i> {html.escape(shown)}</span>" in item, (fld.name, item)


def test_a_field_added_to_the_finding_record_shows_without_a_template_change(lqr_report):
    import dataclasses

    from robust_hsv.reporting.html import render_html
    from robust_hsv.reporting.summary import summary_rows
    from robust_hsv.requirements import Finding

    @dataclasses.dataclass(frozen=True)
    class Extended(Finding):
        altitude_ft: float = 85000.0

    row = summary_rows([lqr_report])[0]
    f = row["findings"][0]
    row["findings"] = (Extended(**{k.name: getattr(f, k.name) for k in dataclasses.fields(f)}),)
    page = render_html([lqr_report], [row])
    assert "<i>altitude_ft</i> 85000</span>" in page


def test_text_is_escaped_not_markup(tmp_path):
    """Whatever text reaches the page (here a manifest's) is escaped by the templates, not inserted as markup."""
    from robust_hsv.reporting.html import render_html

    page = render_html([], manifest={"command": ["robust-hsv", "<script>alert(1)</script>"], "note": "a & b"})
    assert "<script>alert(1)" not in page and "&lt;script&gt;alert(1)&lt;/script&gt;" in page
    assert "a &amp; b" in page
    tags = _parse(page)
    assert [t for t, _ in tags].count("script") == 1  # the page's own sort script, nothing else


def test_robust_margin_bars_follow_the_intervals(ref_reports, reference_run):
    """Every reference design's section has one bar per Mach and uncertainty set, coloured by what its interval
    decides against the requirement: met (proven above it), missed (destabilized below it) or undecided."""
    from robust_hsv.reporting.html import render_html

    reports = [ref_reports[s.name] for s in reference_run["specs"]]
    page = render_html(reports)
    tags = _parse(page)
    sections = [a["data-design"] for t, a in tags if t == "section" and "data-design" in a]
    assert sections == [r.design.name for r in reports]
    bars = [a for t, a in tags if t == "div" and "krow" in a.get("class", "").split() and "axis" not in a["class"]]
    want = []
    for r in reports:
        for margins, need in (
            (r.robust, r.requirements.robust_margin),
            (r.structural, r.requirements.structural_margin),
        ):
            for mach in sorted(margins):
                m = margins[mach]
                want.append("met" if m.lower >= need else "missed" if m.upper < need else "undecided")
    assert len(want) == 4 * len(reports)  # two Mach numbers, two uncertainty sets
    assert [a["class"].split()[1] for a in bars] == want


def test_the_robust_margin_figure_draws_the_requirements_and_keeps_every_bar_on_its_axis(ref_reports, reference_run):
    """robust_margins.png: a line at the structural requirement (1.2 by default), and an x axis that holds every
    interval's ends, the smallest proven one (lqg_hinf_state_m6's 0.072 at Mach 10) included."""
    import matplotlib.pyplot as plt

    from robust_hsv.reporting.robust_plots import robust_margin_bars

    reports = [ref_reports[s.name] for s in reference_run["specs"]]
    fig = robust_margin_bars(reports)
    try:
        ax = fig.axes[0]
        lo, hi = ax.get_xlim()
        ends = [v for r in reports for m in (*r.robust.values(), *r.structural.values()) for v in (m.lower, m.upper)]
        ends = [v for v in ends if np.isfinite(v) and v > 0]
        assert lo < min(ends) and max(ends) < hi, (lo, hi, min(ends), max(ends))
        lines = {float(ln.get_xdata()[0]) for ln in ax.lines}
        assert reports[0].requirements.structural_margin in lines and 1.0 in lines
        assert [t.get_text() for t in ax.get_yticklabels()] == [r.design.name for r in reports]
    finally:
        plt.close(fig)


def test_a_synthesis_status_shows_with_its_message_and_no_word_where_nothing_is_wrong(lqr_report):
    """The design's facts line names the synthesis status only where it is not 'optimal', and then with the
    design's own message (the tuned designs are 'inaccurate' because a tuning target was not all met: saying
    only the word told the reader nothing)."""
    import dataclasses

    from robust_hsv.reporting.html import render_html
    from robust_hsv.synthesis.design import Status

    assert lqr_report.design.status is Status.OPTIMAL
    tags = _parse(render_html([lqr_report]))
    assert not [a for t, a in tags if t == "span" and a.get("class") == "status"]
    msg = "tuning targets not all met: worst shortfall 3 % (delay_margin)"
    design = dataclasses.replace(lqr_report.design, status=Status.INACCURATE, message=msg)
    page = render_html([dataclasses.replace(lqr_report, design=design)])
    assert f"<b>synthesis</b> inaccurate: {msg}</span>" in page


def test_the_spec_panel_is_collapsed_and_long_values_summarised(lqr_report):
    """The spec sits in a closed <details> (read without JavaScript, one click to open), and a long value is
    summarised: 50 worst-case points (as robust tuning writes them) become one line that counts them, under
    SPEC_LINE_MAX and its prefix, instead of thousands of characters."""
    import dataclasses

    from robust_hsv.reporting.html import SPEC_LINE_MAX, render_html

    points = [
        {"name": f"p{i}", "mach": 10.0, "delta": {f"stiffness_eta{j}": 0.123456 for j in range(1, 8)}}
        for i in range(50)
    ]
    spec = {**lqr_report.design.spec, "robust": {"k": 1.3, "points": points}}
    design = dataclasses.replace(lqr_report.design, spec=spec)
    page = render_html([dataclasses.replace(lqr_report, design=design)])
    tags = _parse(page)
    details = [a for t, a in tags if t == "details" and "spec" in a.get("class", "").split()]
    assert len(details) == 1 and "open" not in details[0]
    line = next(ln for ln in page.splitlines() if "points = " in ln)
    assert "50 entries" in line and len(line) < SPEC_LINE_MAX + 200, len(line)
