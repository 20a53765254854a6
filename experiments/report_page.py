"""The HTML of :mod:`experiments.report_html`: tables, an SVG chart of success and SPL by
difficulty, and the page's inline style and script (no network: the page opens from disk).

The script reads one JSON blob (``<script id="data" type="application/json">``): ``agents``
(keys and labels), ``maps`` ({key: {width, height, src}}) and ``episodes`` (one per episode:
``id, scene, difficulty, geodesic, map, start, goal`` and per agent ``success, spl, steps,
collisions, path, hits, video``; ``path`` and ``hits`` in the map's image pixels).
"""

from __future__ import annotations

import html
import json
from typing import Any

DIFFICULTY_ORDER = ("easy", "medium", "hard", "overall")
PALETTE = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2",
           "#17becf", "#7f7f7f", "#bcbd22")

STYLE = """
body{font:14px/1.45 system-ui,sans-serif;margin:1.5em auto;max-width:1200px;color:#222;
padding:0 1em}
table{border-collapse:collapse;margin:.6em 0}td,th{border:1px solid #ccc;padding:2px 6px;
text-align:right}th{background:#f3f3f3;cursor:default}
td:first-child,th:first-child{text-align:left}
#episodes th{cursor:pointer}#episodes tbody tr{cursor:pointer}
#episodes tbody tr:hover{background:#eef}
#episodes tr.sel{background:#dde}.ok{color:#176117}.fail{color:#a11}
#browse{display:flex;gap:1em;align-items:flex-start}#list{flex:1;overflow:auto;max-height:80vh}
#detail{position:sticky;top:0;width:480px;flex:none}
#detail svg{border:1px solid #aaa;max-width:100%;height:auto}
.legend span{display:inline-block;margin-right:1em}.meta{color:#555}pre{white-space:pre-wrap}
.swatch{display:inline-block;width:12px;height:4px;margin-right:4px;vertical-align:middle}
"""

SCRIPT = r"""
const DATA = JSON.parse(document.getElementById('data').textContent);
const tbody = document.querySelector('#episodes tbody');
function cell(v){const td=document.createElement('td');td.textContent=v;return td;}
function fmt(v,d){return (v===null||v===undefined)?'-':Number(v).toFixed(d);}
function rows(){
  tbody.innerHTML='';
  const q=document.getElementById('filter').value.toLowerCase();
  const diff=document.getElementById('difficulty').value;
  for(const ep of DATA.episodes){
    if(diff && ep.difficulty!==diff) continue;
    if(q && !(ep.scene+' '+ep.id).toLowerCase().includes(q)) continue;
    const tr=document.createElement('tr'); tr.dataset.ep=ep.key;
    tr.append(cell(ep.scene),cell(ep.id),cell(ep.difficulty),cell(fmt(ep.geodesic,2)));
    for(const a of DATA.agents){
      const r=ep.agents[a.key]||{};
      const s=cell(r.success===undefined?'-':(r.success>0.5?'yes':'no'));
      s.className=r.success>0.5?'ok':'fail'; s.dataset.agent=a.key; s.dataset.col='success';
      const spl=cell(fmt(r.spl,2)); spl.dataset.agent=a.key; spl.dataset.col='spl';
      tr.append(s,spl,cell(r.steps??'-'),cell(r.collisions??'-'));
    }
    tr.addEventListener('click',()=>show(ep.key));
    tbody.append(tr);
  }
  document.getElementById('shown').textContent=tbody.children.length;
}
let sortCol=-1, sortDir=1;
function sortBy(i){
  sortDir = (sortCol===i) ? -sortDir : 1; sortCol=i;
  const key=r=>{const t=r.children[i].textContent;const n=parseFloat(t);
    return isNaN(n)?t:n;};
  const rs=[...tbody.children].sort((a,b)=>{const x=key(a),y=key(b);
    return (x<y?-1:x>y?1:0)*sortDir;});
  tbody.append(...rs);
}
document.querySelectorAll('#episodes thead tr:last-child th')
  .forEach((th,i)=>th.addEventListener('click',()=>sortBy(i)));
document.getElementById('filter').addEventListener('input',rows);
document.getElementById('difficulty').addEventListener('change',rows);
const NS='http://www.w3.org/2000/svg';
function el(name,attrs){const e=document.createElementNS(NS,name);
  for(const k in attrs) e.setAttribute(k,attrs[k]); return e;}
function show(key){
  const ep=DATA.episodes.find(e=>e.key===key); if(!ep) return;
  for(const tr of tbody.children) tr.classList.toggle('sel', tr.dataset.ep===key);
  const m=DATA.maps[ep.map]; const box=document.getElementById('trajectory');
  box.innerHTML=''; box.dataset.ep=key;
  document.getElementById('detail-title').textContent =
    `${ep.scene} episode ${ep.id} (${ep.difficulty}, geodesic ${fmt(ep.geodesic,2)} m)`;
  if(!m){box.append(document.createTextNode('no map recorded for this scene'));return;}
  const svg=el('svg',{viewBox:`0 0 ${m.width} ${m.height}`,width:Math.min(640,3*m.width),
    id:'trajectory-svg'});
  svg.append(el('image',{href:m.src,x:0,y:0,width:m.width,height:m.height}));
  DATA.agents.forEach(a=>{
    const r=ep.agents[a.key]; if(!r||!r.path) return;
    svg.append(el('polyline',{points:r.path.map(p=>p.join(',')).join(' '),fill:'none',
      stroke:a.color,'stroke-width':1.2,'stroke-opacity':0.85,class:'path','data-agent':a.key}));
    for(const h of r.hits||[]) svg.append(el('path',{d:`M${h[0]-1.5},${h[1]-1.5}l3,3m0,-3l-3,3`,
      stroke:a.color,'stroke-width':0.8,class:'hit'}));
  });
  if(ep.start) svg.append(el('circle',{cx:ep.start[0],cy:ep.start[1],r:2.5,fill:'#000'}));
  if(ep.goal) svg.append(el('circle',{cx:ep.goal[0],cy:ep.goal[1],r:3,fill:'none',
    stroke:'#e00','stroke-width':1.5,class:'goal'}));
  box.append(svg);
  const vids=document.getElementById('videos'); vids.innerHTML='';
  DATA.agents.forEach(a=>{const r=ep.agents[a.key]; if(r&&r.video){
    const link=document.createElement('a'); link.href=r.video; link.textContent=a.label+' replay';
    vids.append(link, document.createTextNode(' '));}});
}
rows();
if(location.hash.startsWith('#ep=')) show(decodeURIComponent(location.hash.slice(4)));
"""


def esc(v: Any) -> str:
    return html.escape(str(v), quote=True)


def table(headers: list[str], body: list[list[Any]], attrs: str = "") -> str:
    head = "".join(f"<th>{esc(h)}</th>" for h in headers)
    rows = "".join("<tr>" + "".join(f"<td>{esc(c)}</td>" for c in r) + "</tr>" for r in body)
    return f"<table {attrs}><thead><tr>{head}</tr></thead><tbody>{rows}</tbody></table>"


def bar_chart(rows: list[dict[str, Any]], agents: list[dict[str, str]], metric: str) -> str:
    """An SVG grouped bar chart of ``metric`` (success or spl, in [0, 1]) by difficulty, one
    bar per agent, with the rows' 95 % intervals as whiskers."""
    by = {(r["difficulty"], r["key"]): r for r in rows}
    diffs = [d for d in DIFFICULTY_ORDER if any(k[0] == d for k in by)]
    bw, gap, h, top = 14, 18, 150, 20
    group = max(len(agents) * bw, 48)
    width = 40 + len(diffs) * (group + gap)
    parts = [f'<svg class="chart" data-metric="{metric}" width="{width}" height="{h + 60}" '
             f'viewBox="0 0 {width} {h + 60}" xmlns="http://www.w3.org/2000/svg">',
             f'<text x="4" y="14" font-size="12">{esc(metric)}</text>']
    for t in (0, 0.5, 1):
        y = top + h * (1 - t)
        parts.append(f'<line x1="34" x2="{width}" y1="{y}" y2="{y}" stroke="#ddd"/>'
                     f'<text x="4" y="{y + 4}" font-size="10">{t:.1f}</text>')
    for i, d in enumerate(diffs):
        x0 = 40 + i * (group + gap)
        parts.append(f'<text x="{x0}" y="{top + h + 16}" font-size="11">{esc(d)}</text>')
        for j, a in enumerate(agents):
            r = by.get((d, a["key"]))
            if r is None:
                continue
            v, x = float(r[metric]), x0 + j * bw
            parts.append(f'<rect x="{x}" y="{top + h * (1 - v):.1f}" width="{bw - 2}" '
                         f'height="{h * v:.1f}" fill="{a["color"]}" data-agent="{esc(a["key"])}" '
                         f'data-difficulty="{esc(d)}" data-value="{v:.4f}"><title>'
                         f'{esc(a["label"])} {esc(d)}: {v:.2f}</title></rect>')
            lo, hi = r.get(f"{metric}_lo"), r.get(f"{metric}_hi")
            if lo is not None and hi is not None:
                xm = x + (bw - 2) / 2
                parts.append(f'<line x1="{xm}" x2="{xm}" y1="{top + h * (1 - hi):.1f}" '
                             f'y2="{top + h * (1 - lo):.1f}" stroke="#000"/>')
    parts.append("</svg>")
    return "".join(parts)


def legend(agents: list[dict[str, str]]) -> str:
    items = "".join(f'<span><i class="swatch" style="background:{a["color"]}"></i>'
                    f'{esc(a["label"])}</span>' for a in agents)
    return f'<p class="legend">{items}</p>'


def episode_table(agents: list[dict[str, str]]) -> str:
    groups = "<th colspan='4'></th>" + "".join(
        f"<th colspan='4' style='text-align:center;color:{a['color']}'>{esc(a['label'])}</th>"
        for a in agents)
    heads = ["scene", "episode", "difficulty", "geodesic (m)"]
    heads += ["success", "SPL", "steps", "collisions"] * len(agents)
    head = f"{groups}</tr><tr>" + "".join(f"<th>{esc(h)}</th>" for h in heads)
    opts = "".join(f'<option value="{d}">{d}</option>' for d in DIFFICULTY_ORDER[:3])
    return (f'<p>filter <input id="filter" placeholder="scene or episode id"> difficulty '
            f'<select id="difficulty"><option value="">all</option>{opts}</select> '
            f'(<span id="shown"></span> shown; click a column to sort, an episode to see it)'
            f'</p><div id="browse"><div id="list"><table id="episodes"><thead><tr>{head}</tr>'
            "</thead><tbody></tbody></table></div><div id='detail'><h3 id='detail-title'>"
            "Episode: click a row</h3><div id='trajectory'></div><div id='videos'></div>"
            "</div></div>")


def page(title: str, sections: list[str], data: dict[str, Any]) -> str:
    """The whole document: ``sections`` (HTML, the episode browser among them), then the
    data and the script."""
    blob = json.dumps(data, separators=(",", ":")).replace("</", "<\\/")
    return ("<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>"
            f"<title>{esc(title)}</title><style>{STYLE}</style></head><body>"
            f"<h1>{esc(title)}</h1>" + "".join(sections)
            + f"<script id='data' type='application/json'>{blob}</script>"
            f"<script>{SCRIPT}</script></body></html>")
