"""The desk in a real browser (headless Chromium through its WebDriver,
selenium): against a live `launch run ... --web`, then against the run's
record (asammdf, a reader no one here wrote).

desk.py URL RUN_DIR OUT.json [SCREENSHOT.png]
desk.py --recorded URL RUN_DIR (the page of `launch web RUN_DIR` on the finished run)

While the run goes: the page loads with the default layout; its speed
plotter's data and its displays are taken from the page (`window.desk`,
the DOM), not from pixels; the MG1 speed-bandwidth slider is dragged; an
out-of-range value is typed into an input field; a layout naming unknown
signals is loaded; a second browser opens the same run, the first closes
and the second still sees ticks advance. Once the run has written its
record, the page's envelopes are checked against it column by column, and
the displays against the record at the tick they show. Prints one JSON
line (also written to OUT.json) for the Rust test to check the rest.
"""

import json
import os
import shutil
import sys
import tempfile
import time

from selenium import webdriver
from selenium.webdriver.chrome.service import Service
from selenium.webdriver.common.action_chains import ActionChains
from selenium.webdriver.common.by import By
from selenium.webdriver.common.keys import Keys


def browser(profile):
    o = webdriver.ChromeOptions()
    o.binary_location = os.environ.get("CHROMIUM", "/usr/bin/chromium")
    for a in ["--headless=new", "--no-sandbox", "--disable-gpu", "--window-size=1500,1100",
              "--no-first-run", "--disable-extensions", f"--user-data-dir={profile}"]:
        o.add_argument(a)
    service = Service(os.environ.get("CHROMEDRIVER", "/usr/bin/chromedriver"))
    return webdriver.Chrome(service=service, options=o)


def wait(what, f, timeout=60.0):
    t0 = time.time()
    while True:
        v = f()
        if v:
            return v
        if time.time() - t0 > timeout:
            raise SystemExit(f"timed out waiting for {what}")
        time.sleep(0.05)


def frame(d):
    return json.loads(d.execute_script("return JSON.stringify(window.desk.frame)") or "null")


def column_start(t0, t1, n, i):
    return t0 + (t1 - t0) * i // max(n, 1)


def main():
    url, run_dir, out = sys.argv[1], sys.argv[2], sys.argv[3]
    shot = sys.argv[4] if len(sys.argv) > 4 else None
    tmp = tempfile.mkdtemp(prefix="desk-test-")
    result = {"profiles": tmp}
    a = browser(os.path.join(tmp, "a"))
    try:
        a.get(url)
        after = int(os.environ.get("DESK_AFTER_TICK", "8000"))
        f = wait(f"frames past tick {after}", lambda: (lambda f: f if f and f["tick"] > after else None)(frame(a)))
        layout = a.execute_script("return window.desk.layout")
        result["layout_title"] = layout["title"]
        result["kinds"] = [i["kind"] for i in layout["instruments"]]
        result["plotted"] = [s["name"] for s in layout["instruments"][0]["signals"]]
        result["displayed"] = [[i["signal"]["name"], i["decimals"]] for i in layout["instruments"] if i["kind"] == "display"]
        # the speed plotter (instrument 0) and the displays, taken together from one frame
        shown = a.execute_script(
            "const f = window.desk.frame; const d = [...document.querySelectorAll('section[data-kind=display] .value')]"
            ".map(e => [e.textContent, Number(e.dataset.tick)]); return JSON.stringify({f, d});")
        shown = json.loads(shown)
        result["frame"] = shown["f"]
        result["display_text"] = shown["d"]
        # the page asked for a column a pixel; the desk understood all it was sent
        result["canvas_width"] = a.execute_script("return document.querySelector('canvas').clientWidth")
        # drag the slider a fifth of its width to the right of its middle
        slider = a.find_element(By.CSS_SELECTOR, "section[data-kind=slider] input")
        before = float(slider.get_attribute("value"))
        ActionChains(a).move_to_element_with_offset(slider, int(slider.size["width"] * 0.2), 0).click().perform()
        value = float(slider.get_attribute("value"))
        result["slider"] = {"before": before, "after": value}
        ok = wait("the slider's calibration answered",
                  lambda: [x for x in a.execute_script("return window.desk.answers") if x.get("type") == "calibration"])
        result["slider_answer"] = ok[-1]
        applied = wait("the calibration applied", lambda: (frame(a) or {}).get("calibrations"))
        result["applied"] = applied
        # an out-of-range value typed into the MG1 bandwidth's input field
        field = [s for s in a.find_elements(By.CSS_SELECTOR, "section[data-kind=input]")
                 if "mg1_ecu.speed_bandwidth_radps" in s.text or "MG1" in s.text][0]
        box = field.find_element(By.CSS_SELECTOR, "input")
        box.clear()
        box.send_keys("1000", Keys.ENTER)
        # the message turns "bad" when the desk's answer comes back, not at once
        def refusal():
            bad = field.find_elements(By.CSS_SELECTOR, ".msg.bad")
            return bad[0].text if bad and "refused" in bad[0].text else None
        result["refusal"] = wait("the refusal on the page", refusal)
        time.sleep(0.5)
        result["applied_after_refusal"] = frame(a)["calibrations"]
        if shot:
            a.set_window_size(1500, 1320)
            a.execute_script("window.scrollTo(0, 0)")
            time.sleep(0.6)
            a.save_screenshot(shot)
        # a layout naming a signal and a characteristic that do not exist
        bad = os.path.join(tmp, "bad-layout.toml")
        with open(bad, "w") as fh:
            fh.write('[[instrument]]\nkind = "plotter"\nsignals = ["sensors.vehicle_sped_mps"]\n'
                     '[[instrument]]\nkind = "slider"\ncharacteristic = "mg1_ecu.nothing_radps"\n')
        a.find_element(By.ID, "layout-file").send_keys(bad)
        err = a.find_element(By.ID, "layout-error")
        result["layout_error"] = wait("the layout refused on the page", lambda: err.text if err.is_displayed() else None)
        result["kinds_after_bad_layout"] = [i["kind"] for i in a.execute_script("return window.desk.layout")["instruments"]]
        # a second browser on the same run
        b = browser(os.path.join(tmp, "b"))
        try:
            b.get(url)
            fb = wait("the second browser's frames", lambda: frame(b))
            result["second"] = {"tick": fb["tick"], "calibrations": fb["calibrations"]}
            result["errors"] = [x for x in a.execute_script("return window.desk.answers") if x.get("type") == "error"]
            a.quit()
            a = None
            t_closed = frame(b)["tick"]
            time.sleep(1.0)
            later = frame(b)
            result["after_close"] = {"tick_closed": t_closed, "tick_later": later["tick"], "over": later["state"]["over"]}
        finally:
            b.quit()
    finally:
        if a is not None:
            a.quit()
        # the browsers' profiles: nothing left in /tmp
        shutil.rmtree(tmp, ignore_errors=True)
    check_against_record(run_dir, result)
    line = json.dumps(result)
    with open(out, "w") as fh:
        fh.write(line)
    print(line)


def recorded(url, run_dir):
    """The finished run's page: the record's whole range, scrolled back to
    its middle, its envelopes the record's; the calibration listed."""
    from asammdf import MDF

    tmp = tempfile.mkdtemp(prefix="desk-test-")
    d = browser(os.path.join(tmp, "r"))
    try:
        d.get(url)
        f = wait("the record's frame", lambda: frame(d))
        n = len(MDF(os.path.join(run_dir, "record.mf4")).get("sensors.tick").samples)
        assert f["mode"] == "recorded" and f["state"]["over"], f["mode"]
        assert f["range"] == [0, n - 1], (f["range"], n)
        mid = n // 2
        d.execute_script("const s = document.getElementById('scroll'); s.value = arguments[0];"
                         "s.dispatchEvent(new Event('input'));", mid)
        f = wait("the page scrolled to the middle", lambda: (lambda f: f if f["end_tick"] == mid and not f["live"] else None)(frame(d)))
        layout = d.execute_script("return window.desk.layout")
        result = {"plotted": [s["name"] for s in layout["instruments"][0]["signals"]], "frame": f, "display_text": [], "displayed": []}
    finally:
        d.quit()
        shutil.rmtree(tmp, ignore_errors=True)
    check_against_record(run_dir, result)
    out = {"range": f["range"], "end_tick": f["end_tick"], "columns_compared": result["columns_compared"],
           "plot_ticks": result["plot_ticks"], "calibrations": f["calibrations"]}
    print(json.dumps(out))


def check_against_record(run_dir, result):
    """The page's envelopes and displays against the run's record."""
    from asammdf import MDF

    t0 = time.time()
    while not os.path.exists(os.path.join(run_dir, "summary.json")):
        if time.time() - t0 > 300:
            raise SystemExit("the run wrote no summary.json")
        time.sleep(0.2)
    mdf = MDF(os.path.join(run_dir, "record.mf4"))
    ticks = mdf.get("sensors.tick").samples.astype("int64")
    assert (ticks == range(len(ticks))).all(), "a record of every tick (--raster-ms 1)"
    f = result["frame"]
    plot = [p for p in f["plots"] if p["index"] == 0][0]
    compared = 0
    for name, env in zip(result["plotted"], plot["series"]):
        values = mdf.get(name).samples
        for i in range(plot["columns"]):
            a, b = column_start(plot["t0"], plot["t1"], plot["columns"], i), column_start(plot["t0"], plot["t1"], plot["columns"], i + 1)
            if a == b:
                assert env["min"][i] is None and env["max"][i] is None, (name, i)
                continue
            lo, hi = float(values[a:b].min()), float(values[a:b].max())
            assert env["min"][i] == lo and env["max"][i] == hi, (name, i, a, b, env["min"][i], lo, env["max"][i], hi)
            compared += 1
    result["columns_compared"] = compared
    result["plot_ticks"] = [plot["t0"], plot["t1"], plot["columns"]]
    # the displays: the record's value at the tick each shows, rounded as it is
    shown = []
    for (text, tick), (name, decimals) in zip(result["display_text"], result["displayed"]):
        v = float(mdf.get(name).samples[tick])
        # JavaScript's toFixed and Python's format may round a tie apart: within half a last digit
        ok = text == f"{v:.{decimals}f}" or abs(float(text) - v) <= 0.5 * 10 ** -decimals * (1 + 1e-9)
        assert ok, (name, tick, text, v)
        shown.append([name, tick, text, v])
    result["displays_checked"] = shown
    del result["frame"]


if __name__ == "__main__":
    if sys.argv[1] == "--recorded":
        recorded(sys.argv[2], sys.argv[3])
    else:
        main()
