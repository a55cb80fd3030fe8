// The dashboard's logic: lists experiments, draws one experiment's learning curves with the tuned
// baselines (Chart.js, served by the API from Debian's libjs-chart.js), fills the comparison and
// paired-test tables, and polls every 2 s while anything shown can still change.
'use strict';

const API = '/api/v1';
const POLL_MS = 2000;
const TOKEN_KEY = 'activesense.token';
const ACTIVE = new Set(['PENDING', 'RUNNING']);
// Okabe & Ito's colour-blind-safe palette; the learned policy is always blue.
const COLOURS = {learned: '#0072B2', pointing: '#E69F00', panning: '#009E73', greedy: '#D55E00',
                 ball: '#CC79A7'};
const SPARE_COLOURS = ['#56B4E9', '#F0E442', '#000000'];
const ID_PATTERN = /^[A-Za-z0-9][A-Za-z0-9._-]{0,63}$/;

const state = {experiments: [], selected: null, detailDone: false, timer: null, charts: {},
               tuned: new Set()};

function $(id) { return document.getElementById(id); }

function colourOf(name, i) {
  return COLOURS[name] || SPARE_COLOURS[i % SPARE_COLOURS.length];
}

// Every call carries the token, once there is one (every /api/v1 route but /healthz, /version
// and /metrics needs one).
async function api(path) {
  const headers = {Accept: 'application/json'};
  const token = sessionStorage.getItem(TOKEN_KEY);
  if (token) headers.Authorization = 'Bearer ' + token;
  const r = await fetch(API + path, {headers, cache: 'no-store'});
  const text = await r.text();
  let body = null;
  try { body = JSON.parse(text); } catch (e) { body = null; }
  if (!r.ok) {
    const why = body && body.message ? body.error_code + ': ' + body.message : 'HTTP ' + r.status;
    throw new Error(why);
  }
  return body;
}

// Every page of a paged list.
async function allPages(path, key) {
  const out = [];
  let token = null;
  for (let page = 0; page < 100; ++page) {
    const sep = path.includes('?') ? '&' : '?';
    const body = await api(path + sep + 'max_results=1000' +
                           (token ? '&page_token=' + encodeURIComponent(token) : ''));
    out.push(...body[key]);
    if (!body.next_page_token) break;
    token = body.next_page_token;
  }
  return out;
}

function cell(row, text, numeric) {
  const td = document.createElement('td');
  td.textContent = text;
  if (numeric) td.className = 'num';
  row.appendChild(td);
  return td;
}

function headerCell(row, text) {
  const th = document.createElement('th');
  th.scope = 'row';
  th.textContent = text;
  row.appendChild(th);
  return th;
}

const pct = (x) => (x == null ? '–' : (100 * x).toFixed(1) + ' %');
const pctPm = (x, ci) => (x == null ? '–' : (100 * x).toFixed(1) + ' ± ' + (100 * ci).toFixed(1) + ' %');
const num = (x, digits) => (x == null ? '–' : Number(x).toFixed(digits));
const pm = (x, ci) => (x == null ? '–' : num(x, 3) + ' ± ' + num(ci, 3));

function showError(id, error) {
  const p = $(id);
  p.hidden = !error;
  p.textContent = error ? String(error.message || error) : '';
}

function progressText(e) {
  const p = e.progress || {};
  let text = p.batches_done + ' / ' + p.batches_total + ' batches';
  if (e.phase && e.phase !== 'training' && p.phase_episodes_total > 0)
    text += '; ' + e.phase + ' ' + p.phase_episodes_done + ' / ' + p.phase_episodes_total +
            ' episodes';
  return text;
}

function renderList() {
  const tbody = $('experiments').tBodies[0];
  tbody.replaceChildren();
  for (const e of [...state.experiments].reverse()) {
    const tr = document.createElement('tr');
    tr.dataset.id = e.id;
    if (e.id === state.selected) tr.className = 'selected';
    const th = headerCell(tr, '');
    const a = document.createElement('a');
    a.href = '#' + e.id;
    a.textContent = e.name || e.id;
    if (e.id === state.selected) a.setAttribute('aria-current', 'true');
    th.appendChild(a);
    if (e.name) {
      const id = document.createElement('span');
      id.className = 'id';
      id.textContent = e.id;
      th.append(' ', id);
    }
    const st = cell(tr, e.state);
    st.className = 'state-' + e.state;
    cell(tr, progressText(e));
    const td = document.createElement('td');
    const time = document.createElement('time');
    time.dateTime = e.created_at;
    time.textContent = String(e.created_at).replace('T', ' ').replace(/\.\d+Z$/, 'Z');
    td.appendChild(time);
    tr.appendChild(td);
    tbody.appendChild(tr);
  }
}

function baselineLines(evaluation, metric) {
  if (!evaluation) return [];
  return (evaluation.evaluation || [])
      .filter((s) => s.policy !== 'learned')
      .map((s, i) => ({name: s.policy, value: s.summary[metric], colour: colourOf(s.policy, i)}));
}

// The configuration's baselines are tuned first; the others ("also") run as they are.
function strategyLabel(name) {
  if (name === 'learned') return 'learned (LSPI)';
  return state.tuned.has(name) ? name + ' (tuned)' : name;
}

function drawChart(canvasId, batches, evaluation, metric, scale, unit) {
  if (typeof Chart === 'undefined') return;
  const labels = batches.map((b) => b.batch);
  const learned = batches.map((b) => scale * b.report.summary[metric]);
  const datasets = [{label: 'learned (LSPI, per batch)', data: learned, borderColor: COLOURS.learned,
                     backgroundColor: COLOURS.learned, pointRadius: 2, borderWidth: 2}];
  for (const line of baselineLines(evaluation, metric))
    datasets.push({label: strategyLabel(line.name), data: labels.map(() => scale * line.value),
                   borderColor: line.colour, backgroundColor: line.colour, borderDash: [6, 4],
                   pointRadius: 0, borderWidth: 2});
  const options = {
    animation: false, responsive: true, maintainAspectRatio: false,
    scales: {x: {title: {display: true, text: 'training batch'}},
             y: {title: {display: true, text: unit}}},
    plugins: {legend: {position: 'bottom', labels: {boxWidth: 18}}},
  };
  const old = state.charts[canvasId];
  if (old) {
    old.data.labels = labels;
    old.data.datasets = datasets;
    old.update();
    return;
  }
  state.charts[canvasId] = new Chart($(canvasId), {type: 'line', data: {labels, datasets}, options});
}

function renderBatches(batches) {
  const tbody = $('batches').tBodies[0];
  tbody.replaceChildren();
  for (const b of batches) {
    const s = b.report.summary;
    const tr = document.createElement('tr');
    headerCell(tr, String(b.batch));
    cell(tr, String(s.episodes), true);
    cell(tr, num(s.return_mean, 3), true);
    cell(tr, pct(s.success_ratio), true);
    cell(tr, pct(s.lost_ball_fraction), true);
    tbody.appendChild(tr);
  }
}

function renderEvaluation(evaluation) {
  $('no-evaluation').hidden = !!evaluation;
  $('comparison').hidden = !evaluation;
  $('paired').hidden = !evaluation;
  const rows = $('comparison').tBodies[0];
  const pairs = $('paired').tBodies[0];
  rows.replaceChildren();
  pairs.replaceChildren();
  if (!evaluation) return;
  for (const e of evaluation.evaluation || []) {
    const s = e.summary;
    const tr = document.createElement('tr');
    tr.dataset.policy = e.policy;
    headerCell(tr, strategyLabel(e.policy));
    cell(tr, String(s.episodes), true);
    cell(tr, pctPm(s.success_ratio, s.success_ci95), true);
    cell(tr, pm(s.return_mean, s.return_ci95), true);
    cell(tr, pct(s.lost_ball_fraction), true);
    cell(tr, String(s.goals), true);
    rows.appendChild(tr);
  }
  for (const p of evaluation.paired || []) {
    const tr = document.createElement('tr');
    tr.dataset.pair = p.a + '/' + p.b;
    headerCell(tr, p.a + ' vs ' + p.b);
    cell(tr, String(p.episodes), true);
    cell(tr, num(p.return_difference.mean, 3), true);
    const ci = p.return_difference.ci95 || [];
    cell(tr, '[' + num(ci[0], 3) + ', ' + num(ci[1], 3) + ']', true);
    cell(tr, String(p.goals.a_only), true);
    cell(tr, String(p.goals.b_only), true);
    cell(tr, p.goals.mcnemar_p == null ? '–' : Number(p.goals.mcnemar_p).toPrecision(3), true);
    pairs.appendChild(tr);
  }
}

async function downloadPolicy(event) {
  // With a token the plain link would be refused: fetch with the header, save the bytes.
  const token = sessionStorage.getItem(TOKEN_KEY);
  if (!token) return;
  event.preventDefault();
  try {
    const r = await fetch(event.currentTarget.href, {headers: {Authorization: 'Bearer ' + token}});
    if (!r.ok) throw new Error('policy download: HTTP ' + r.status);
    const url = URL.createObjectURL(await r.blob());
    const a = document.createElement('a');
    a.href = url;
    a.download = event.currentTarget.getAttribute('download');
    a.click();
    setTimeout(() => URL.revokeObjectURL(url), 1000);
  } catch (e) {
    showError('detail-error', e);
  }
}

async function refreshDetail() {
  const id = state.selected;
  if (!id) return;
  const path = '/experiments/' + encodeURIComponent(id);
  const e = await api(path);
  const [batches, evaluations] =
      await Promise.all([allPages(path + '/batches', 'batches'), api(path + '/evaluations')]);
  if (id !== state.selected) return;
  const evaluation = evaluations.evaluations.length ? evaluations.evaluations[0] : null;
  const section = (e.config && e.config.evaluation) || {};
  state.tuned = new Set(section.baselines || []);
  $('detail').hidden = false;
  $('detail-heading').textContent = 'Experiment ' + (e.name ? e.name + ' (' + e.id + ')' : e.id);
  $('detail-status').textContent = e.state + ', ' + progressText(e) +
      (e.error ? '; error: ' + e.error : '') +
      (e.finished_at ? '; finished ' + e.finished_at : '');
  const link = $('policy-link');
  link.hidden = batches.length === 0;
  link.href = API + path + '/policies/latest';
  link.setAttribute('download', 'policy-' + e.id + '.json');
  drawChart('chart-return', batches, evaluation, 'return_mean', 1, 'reward per episode');
  drawChart('chart-success', batches, evaluation, 'success_ratio', 100, '% of episodes');
  drawChart('chart-lost', batches, evaluation, 'lost_ball_fraction', 100, '% of episodes');
  renderBatches(batches);
  renderEvaluation(evaluation);
  $('detail').dataset.batches = String(batches.length);
  $('detail').dataset.state = e.state;
  // A finished experiment changes no more (its evaluation is stored before it ends).
  state.detailDone = !ACTIVE.has(e.state);
  showError('detail-error', null);
}

function select(id) {
  if (!ID_PATTERN.test(id) || id === state.selected) return;
  state.selected = id;
  state.detailDone = false;
  for (const c of Object.values(state.charts)) c.destroy();
  state.charts = {};
  renderList();
}

// The experiment the address names (#exp-…). A fragment that is not percent-decodable or not an
// id is reported, not thrown: an exception here left the whole page blank (found in review).
function experimentFromHash() {
  const raw = location.hash.slice(1);
  if (!raw) return {id: ''};
  let text;
  try {
    text = decodeURIComponent(raw);
  } catch (e) {
    return {id: '', error: 'the address after # is not a valid experiment id (bad percent-encoding)'};
  }
  if (!ID_PATTERN.test(text))
    return {id: '', error: 'the address after # is not a valid experiment id: ' + text.slice(0, 64)};
  return {id: text};
}

async function tick() {
  state.timer = null;
  try {
    state.experiments = await allPages('/experiments', 'experiments');
    showError('list-error', null);
  } catch (e) {
    showError('list-error', e);
  }
  const fromHash = experimentFromHash();
  if (fromHash.error) showError('list-error', fromHash.error);
  if (fromHash.id) select(fromHash.id);
  else if (!state.selected && state.experiments.length) {
    const running = state.experiments.filter((e) => ACTIVE.has(e.state));
    select((running.length ? running : state.experiments).at(-1).id);
  }
  renderList();
  if (state.selected && !state.detailDone) {
    try {
      await refreshDetail();
    } catch (e) {
      $('detail').hidden = false;
      showError('detail-error', e);
      // An experiment that is not there (a mistyped or deleted id) will not appear by polling.
      if (String(e.message).startsWith('RESOURCE_DOES_NOT_EXIST')) state.detailDone = true;
    }
  }
  const anyActive = state.experiments.some((e) => ACTIVE.has(e.state));
  const live = anyActive || (state.selected && !state.detailDone);
  document.body.dataset.polling = live ? 'yes' : 'no';
  $('live').textContent = live ? 'Live: updating every ' + POLL_MS / 1000 + ' s.'
                               : 'Not updating: no experiment is pending or running. Reload to check again.';
  if (live) state.timer = setTimeout(tick, POLL_MS);
}

function restart() {
  if (state.timer) clearTimeout(state.timer);
  tick();
}

// A link may carry a token in its fragment (#token=TOKEN, or #token=TOKEN&exp-… to open an
// experiment): fragments never reach a server or its logs. It is moved into this tab's session
// storage and taken out of the address bar (and history) at once, so that it is neither shown nor
// bookmarked nor shared with the URL.
function tokenFromHash() {
  const raw = location.hash.slice(1);
  if (!raw.startsWith('token=')) return;
  const amp = raw.indexOf('&');
  const token = raw.slice('token='.length, amp < 0 ? raw.length : amp);
  const rest = amp < 0 ? '' : raw.slice(amp + 1);
  if (/^[\x21-\x7e]{1,1024}$/.test(token)) sessionStorage.setItem(TOKEN_KEY, token);
  history.replaceState(null, '', location.pathname + location.search + (rest ? '#' + rest : ''));
}

function init() {
  tokenFromHash();
  const input = $('token');
  input.value = sessionStorage.getItem(TOKEN_KEY) || '';
  $('token-form').addEventListener('submit', (ev) => {
    ev.preventDefault();
    if (input.value) sessionStorage.setItem(TOKEN_KEY, input.value);
    else sessionStorage.removeItem(TOKEN_KEY);
    restart();
  });
  $('token-clear').addEventListener('click', () => {
    sessionStorage.removeItem(TOKEN_KEY);
    input.value = '';
    restart();
  });
  $('policy-link').addEventListener('click', downloadPolicy);
  window.addEventListener('hashchange', () => {
    tokenFromHash();
    input.value = sessionStorage.getItem(TOKEN_KEY) || '';
    restart();
  });
  tick();
}

document.addEventListener('DOMContentLoaded', init);
