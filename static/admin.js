// Every <time datetime="..."> of the admin pages, shown in the reader's
// local time (the ISO text stays in the title, and is what a page without
// JavaScript shows). Run at load and by the overview after each update.
function localTimes(root) {
  root.querySelectorAll('time[datetime]').forEach(function (t) {
    if (t.dataset.local === t.getAttribute('datetime')) return;
    const iso = t.getAttribute('datetime');
    const d = new Date(iso);
    if (isNaN(d.getTime())) return;
    t.title = iso + ' (UTC)';
    t.textContent = d.toLocaleString(undefined, { year: 'numeric', month: 'short', day: 'numeric', hour: '2-digit', minute: '2-digit', second: '2-digit' });
    t.dataset.local = iso;
  });
}
if (document.readyState === 'loading') {
  document.addEventListener('DOMContentLoaded', function () { localTimes(document); });
} else {
  localTimes(document);
}

// The buttons that delete or archive ask once more (the forms work without
// this: a browser without JavaScript sends them at the first press).
document.addEventListener('submit', function (e) {
  const message = e.target.dataset && e.target.dataset.confirm;
  if (message && !window.confirm(message)) e.preventDefault();
});

// The admin overview's live activity: follows /admin/api/overview/live
// (server-sent events, an `overview` at each change, at most one a second)
// and refreshes the numbers in place. A file of its own, not an inline
// script: the Content-Security-Policy runs scripts from this origin's files only.
(function () {
  // The study's path prefix behind a reverse proxy ("" without one), from the page.
  const meta = document.querySelector('meta[name="sophie-base"]');
  const base = meta ? meta.content : '';
  function cells(values) {
    return values.map(function (v) { return '<td class="num">' + esc(v) + '</td>'; }).join('');
  }
  function esc(s) { return String(s).replace(/[&<>"']/g, function (c) { return '&#' + c.charCodeAt(0) + ';'; }); }
  // An assignment's counts ({"baseline": 3, ...}) or candidates (["baseline", ...])
  // as words, as the page writes them.
  function counts(text) {
    try {
      const o = JSON.parse(text);
      if (Array.isArray(o)) return o.join(', ');
      return Object.keys(o).map(function (k) { return k + ' ' + o[k]; }).join(' · ');
    } catch (e) { return text; }
  }
  // A server time as the page writes it: a <time> that localTimes turns local.
  function when(iso) { return '<time datetime="' + esc(iso) + '">' + esc(iso) + '</time>'; }
  function sessionLink(id) {
    return '<a href="' + esc(base + '/admin/sessions/' + id) + '"><code>' + esc(id) + '</code></a>';
  }
  function show(o) {
    document.getElementById('completed').textContent = o.completed;
    document.getElementById('active-now').textContent = o.active_now;
    document.getElementById('updated').innerHTML = when(o.now);
    document.querySelector('#by-stage tbody').innerHTML = o.conditions.map(function (c) {
      return '<tr><td>' + esc(c.condition) + '</td>' + cells(c.by_stage.concat([c.total])) + '</tr>';
    }).join('');
    document.querySelector('#funnel tbody').innerHTML = o.conditions.map(function (c) {
      const f = c.funnel, a = c.abandoned;
      return '<tr><td>' + esc(c.condition) + '</td>' + cells([f.consented, f.started, f.tested, f.surveyed, c.active, a.consented, a.training, a.testing, c.completion]) + '</tr>';
    }).join('');
    document.querySelector('#assignments tbody').innerHTML = o.recent_assignments.map(function (a) {
      return '<tr><td>' + when(a.assigned_at) + '</td><td>' + sessionLink(a.session_id) + '</td><td>' + esc(a.policy) + '</td><td>' +
        esc(counts(a.counts)) + '</td><td>' + esc(counts(a.candidates)) + '</td><td class="num">' + esc(a.draw) + '</td><td>' + esc(a.condition) + '</td></tr>';
    }).join('');
    const playing = document.querySelector('#playing-now tbody');
    if (playing) {
      playing.innerHTML = o.playing_now.map(function (s) {
        return '<tr><td>' + sessionLink(s.session_id) + '</td><td>' + esc(s.condition) + '</td><td>' + esc(s.stage) + '</td><td class="num">' + esc(s.events) +
          '</td><td>' + when(s.last_seen_at) + '</td><td><a class="live-badge" href="' + esc(base + '/admin/sessions/' + s.session_id) + '">watch</a></td></tr>';
      }).join('');
      document.getElementById('playing-count').textContent = o.playing_now.length;
    }
    localTimes(document);
    document.body.dataset.overviewUpdates = String(Number(document.body.dataset.overviewUpdates || 0) + 1);
  }
  if (!document.getElementById('by-stage')) return;
  if (window.EventSource) {
    // EventSource reconnects by itself after a network error.
    const source = new EventSource(base + '/admin/api/overview/live');
    source.addEventListener('overview', function (e) { show(JSON.parse(e.data)); });
  } else {
    setInterval(async function () {
      try {
        const r = await fetch(base + '/admin/api/overview', { credentials: 'same-origin' });
        if (r.ok) show(await r.json());
      } catch (e) { /* the next poll tries again */ }
    }, 5000);
  }
})();

// "Copy" beside the study URL: selects the field and copies it (the field
// stays selectable by hand where the clipboard is not allowed).
(function () {
  document.querySelectorAll('button[data-copy]').forEach(function (button) {
    button.addEventListener('click', function () {
      const field = document.getElementById(button.dataset.copy);
      if (!field) return;
      field.select();
      if (navigator.clipboard) {
        navigator.clipboard.writeText(field.value).then(function () { button.textContent = 'Copied'; }, function () {});
      }
    });
  });
})();
