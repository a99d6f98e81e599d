#!/usr/bin/python3
"""Drives headless Chromium over the DevTools protocol (--remote-debugging-pipe: JSON messages ending
in NUL on fds 3 and 4, no extra package) for the browser tests of the live view. Opens URL, then at
each of the given seconds after the load prints one line
    at=<s> dataset=<JSON of document.body.dataset> boxes=<JSON: chart title -> [x,y,w,h,points]>
    errors=<JSON list of the page's uncaught exceptions so far> png=<file>
with a screenshot of the page saved to <prefix>-<k>.png.
Usage: cdp.py CHROMIUM URL PREFIX WIDTH HEIGHT T1 [T2 ...]"""
import base64
import json
import os
import subprocess
import sys
import tempfile
import time

chromium, url, prefix, width, height = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4]), int(sys.argv[5])
times = [float(t) for t in sys.argv[6:]]
profile = tempfile.mkdtemp(prefix="silo-chromium-")
to_chrome_r, to_chrome_w = os.pipe()
from_chrome_r, from_chrome_w = os.pipe()


def child_fds():  # runs before the close of other fds, which keeps 3 and 4 (pass_fds)
    os.dup2(to_chrome_r, 3)
    os.dup2(from_chrome_w, 4)


proc = subprocess.Popen(
    [chromium, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
     "--disable-background-networking", "--disable-component-update", "--disable-sync", "--hide-scrollbars",
     "--user-data-dir=" + profile, "--remote-debugging-pipe", "--window-size=%d,%d" % (width, height), "about:blank"],
    pass_fds=(3, 4), preexec_fn=child_fds, stdout=subprocess.DEVNULL, stderr=open(os.environ.get("CDP_LOG", "/dev/null"), "w"))
os.close(to_chrome_r)
os.close(from_chrome_w)
buffer = b""
next_id = 0
exceptions = []  # uncaught script errors of the page (Runtime.exceptionThrown)


def call(method, params=None, session=None, timeout=30):
    global buffer, next_id
    next_id += 1
    msg = {"id": next_id, "method": method, "params": params or {}}
    if session:
        msg["sessionId"] = session
    os.write(to_chrome_w, json.dumps(msg).encode() + b"\0")
    deadline = time.time() + timeout
    while time.time() < deadline:
        while b"\0" in buffer:
            raw, buffer = buffer.split(b"\0", 1)
            reply = json.loads(raw)
            if reply.get("method") == "Runtime.exceptionThrown":
                d = reply["params"]["exceptionDetails"]
                exceptions.append((d.get("exception") or {}).get("description", d.get("text", "?")).splitlines()[0])
            if reply.get("id") == next_id:
                if "error" in reply:
                    raise SystemExit("cdp: %s: %s" % (method, reply["error"]))
                return reply.get("result", {})
        chunk = os.read(from_chrome_r, 1 << 20)
        if not chunk:
            raise SystemExit("cdp: chromium closed the pipe")
        buffer += chunk
    raise SystemExit("cdp: no answer to " + method)


try:
    target = call("Target.createTarget", {"url": "about:blank"})["targetId"]
    session = call("Target.attachToTarget", {"targetId": target, "flatten": True})["sessionId"]
    call("Emulation.setDeviceMetricsOverride", {"width": width, "height": height, "deviceScaleFactor": 1, "mobile": False}, session)
    call("Page.enable", {}, session)
    call("Runtime.enable", {}, session)
    call("Page.navigate", {"url": url}, session)
    start = time.time()
    probe = ("JSON.stringify({d: Object.assign({}, document.body.dataset), b: Object.fromEntries("
             "[...document.querySelectorAll('canvas')].map(c => [c.dataset.title, "
             "(c.dataset.box || '0,0,0,0').split(',').map(Number).concat([+(c.dataset.points || 0)])]))})")
    for k, at in enumerate(times):
        time.sleep(max(0.0, start + at - time.time()))
        r = call("Runtime.evaluate", {"expression": probe, "returnByValue": True}, session)
        value = json.loads(r["result"]["value"])
        shot = call("Page.captureScreenshot", {"format": "png", "captureBeyondViewport": False}, session)
        png = "%s-%d.png" % (prefix, k)
        with open(png, "wb") as f:
            f.write(base64.b64decode(shot["data"]))
        print("at=%.1f dataset=%s boxes=%s errors=%s png=%s" % (time.time() - start, json.dumps(value["d"]), json.dumps(value["b"]),
              json.dumps(exceptions), png), flush=True)
finally:
    try:
        call("Browser.close", timeout=5)
    except BaseException:
        pass
    try:
        proc.wait(timeout=10)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
    subprocess.run(["rm", "-rf", profile])
