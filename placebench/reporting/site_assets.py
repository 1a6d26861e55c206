"""The site's stylesheet and script, written next to its pages (nothing is loaded from another host)."""

CSS = """\
*{box-sizing:border-box}
body{font-family:sans-serif;margin:0 auto;padding:1em;max-width:1240px;line-height:1.4;color:#222}
nav{margin-bottom:1em;font-size:90%}
img{max-width:100%;height:auto}
.scroll{overflow-x:auto;max-width:100%}
table{border-collapse:collapse;font-size:85%;margin:.5em 0}
td,th{border:1px solid #bbb;padding:2px 6px;text-align:right;vertical-align:top}
td.text,th.text{text-align:left}
#leaderboard{font-size:72%}
#leaderboard td,#leaderboard th{padding:2px 3px}
th.sortable{cursor:pointer;background:#eef}
th.sortable::after{content:" \\2195";color:#888}
code,pre{font-size:85%;background:#f4f4f4;overflow-wrap:anywhere;white-space:pre-wrap}
.frames{display:flex;flex-wrap:wrap;gap:8px}
.frames figure{margin:0;text-align:center;font-size:80%}
.frames img{width:192px;image-rendering:pixelated}
.gallery{display:grid;grid-template-columns:repeat(auto-fill,minmax(540px,1fr));gap:4px}
.match{display:flex;gap:6px;align-items:flex-start;margin:4px 0;padding:4px;border:1px solid #ccc}
.match.correct{border-color:#2a2}.match.wrong{border-color:#c22}
.match figure{margin:0;text-align:center;font-size:80%}
.match img{width:128px;image-rendering:pixelated}
.note{color:#555;font-size:90%}
.figures{display:flex;flex-wrap:wrap;gap:8px}
.figures figure{margin:0;text-align:center;font-size:80%;max-width:100%}
.figures img{width:550px}
img.route{width:605px}
"""

JS = """\
// Sorting of the leaderboard by any column and filtering by adapter family.
(function () {
  function value(cell) {
    var text = cell.getAttribute('data-v');
    if (text === null) { text = cell.textContent; }
    var number = parseFloat(text);
    return isNaN(number) ? text.toLowerCase() : number;
  }
  function compare(a, b) {
    if (typeof a === typeof b) { return a < b ? -1 : a > b ? 1 : 0; }
    return typeof a === 'number' ? -1 : 1;
  }
  document.querySelectorAll('table.sortable').forEach(function (table) {
    var heads = table.querySelectorAll('thead th');
    heads.forEach(function (head, column) {
      head.classList.add('sortable');
      head.setAttribute('title', 'sort by this column');
      head.addEventListener('click', function () {
        var body = table.tBodies[0];
        var rows = Array.prototype.slice.call(body.rows);
        var ascending = head.getAttribute('data-order') !== 'ascending';
        heads.forEach(function (h) { h.removeAttribute('data-order'); });
        head.setAttribute('data-order', ascending ? 'ascending' : 'descending');
        rows.sort(function (r, s) {
          var result = compare(value(r.cells[column]), value(s.cells[column]));
          return ascending ? result : -result;
        });
        rows.forEach(function (row) { body.appendChild(row); });
      });
    });
  });
  document.querySelectorAll('select.family-filter').forEach(function (select) {
    var table = document.getElementById(select.getAttribute('data-table'));
    select.addEventListener('change', function () {
      Array.prototype.forEach.call(table.tBodies[0].rows, function (row) {
        var shown = select.value === '' || row.getAttribute('data-family') === select.value;
        row.style.display = shown ? '' : 'none';
      });
    });
  });
})();
"""
