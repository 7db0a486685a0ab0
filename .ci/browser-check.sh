#!/usr/bin/env bash
# Loads the generated reproduction report in headless Chromium and fails unless the page is
# not blank, every image loads and the tables are there (issue 8). Needs the release binary
# and Debian's chromium; .ci/run installs it. Usage: .ci/browser-check.sh [BINARY]
set -euo pipefail
bin=${1:-target/release/ultrapose}
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
"$bin" reproduce --out "$out/report" --check > "$out/reproduce.log"
# A page of the same origin (file://) that loads the report in a frame and inspects it.
cat > "$out/report/browser-check.html" <<'HTML'
<!DOCTYPE html><html><body><div id="result">pending</div>
<iframe id="f" src="index.html" style="width:1200px;height:900px"></iframe>
<script>
document.getElementById('f').onload = function () {
  const d = this.contentDocument;
  const imgs = Array.from(d.images);
  const bad = imgs.filter(i => !(i.complete && i.naturalWidth > 0)).map(i => i.getAttribute('src'));
  document.getElementById('result').textContent = 'RESULT ' + JSON.stringify({
    images: imgs.length, bad: bad, tables: d.querySelectorAll('table').length,
    rows: d.querySelectorAll('tr').length, text: (d.body ? d.body.innerText.length : 0)
  });
};
</script></body></html>
HTML
chromium --headless --no-sandbox --disable-gpu --disable-quic --no-first-run \
  --disable-background-networking --disable-component-update --disable-sync \
  --user-data-dir="$out/profile" --allow-file-access-from-files --virtual-time-budget=20000 \
  --dump-dom "file://$out/report/browser-check.html" 2>/dev/null > "$out/dom.html"
python3 - "$out/dom.html" <<'PY'
import json, re, sys
dom = open(sys.argv[1], encoding="utf-8").read()
m = re.search(r"RESULT (\{.*?\})<", dom)
if not m:
    sys.exit("browser check: the report did not finish loading in headless Chromium")
r = json.loads(m.group(1))
problems = []
if r["text"] < 2000:
    problems.append(f"page nearly blank ({r['text']} characters of text)")
if r["images"] < 10:
    problems.append(f"only {r['images']} images on the page")
if r["bad"]:
    problems.append(f"images that did not load: {r['bad']}")
if r["tables"] < 3 or r["rows"] < 50:
    problems.append(f"tables missing ({r['tables']} tables, {r['rows']} rows)")
if problems:
    sys.exit("browser check failed: " + "; ".join(problems))
print(f"browser check: {r['images']} images loaded, {r['tables']} tables with {r['rows']} rows, {r['text']} characters")
PY
