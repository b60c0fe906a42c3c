// The replay player of marlflow's HTML report (vanilla JavaScript, nothing fetched). Every
// element .mf-player names (data-replay) the JSON script element holding its record
// (marlflow eval --record K: {"agents", "landmarks", "episode_length", "episodes": [{"env",
// "landmarks": [[x, y]...], "frames": [{"step", "agents": [[x, y]...], "actions": [...],
// "edges": [[j, i]...], "symbols": [...]}]}]}) in data-replay. The player draws one frame of one
// episode as SVG in world coordinates (y up): landmarks with their covered radius (0.1) and tau
// (0.15) dashed, agents as circles of the MPE agent size (0.15), red-outlined while two agents are
// closer than 0.3 (a collision), and for GACRL records the communication edges j -> i (i hears
// j) and each agent's message symbol. data-frame on the player is the frame drawn last.
// URL hash #autoplay starts every player.
(function() {
'use strict';

var AGENT_R = 0.15;
var COVERED_R = 0.1;
var TAU_R = 0.15;
var COLLISION_D = 0.3;
var FRAMES_PER_S = 8;
var COLOURS = [
  '#1f77b4', '#2ca02c', '#9467bd', '#ff7f0e', '#17becf', '#8c564b', '#e377c2', '#bcbd22', '#7f7f7f',
  '#393b79'
];

function reportError(message) {
  if (window.mfReportError) window.mfReportError(message);
  console.error('marlflow player error: ' + message);
}

function html(tag, attrs, parent, text) {
  var e = document.createElement(tag);
  for (var k in attrs) e.setAttribute(k, attrs[k]);
  if (text !== undefined) e.textContent = text;
  if (parent) parent.appendChild(e);
  return e;
}

function isPoint(p) {
  return Array.isArray(p) && p.length >= 2 && isFinite(p[0]) && isFinite(p[1]);
}

// Throws an Error saying what is wrong with the record.
function check(record) {
  if (!record || typeof record !== 'object') throw new Error('the record is not an object');
  if (!Array.isArray(record.episodes) || record.episodes.length === 0)
    throw new Error('the record has no episodes');
  record.episodes.forEach(function(ep, e) {
    if (!Array.isArray(ep.frames) || ep.frames.length === 0)
      throw new Error('episode ' + e + ' has no frames');
    if (!Array.isArray(ep.landmarks) || !ep.landmarks.every(isPoint))
      throw new Error('episode ' + e + ': landmarks are not [x, y] points');
    ep.frames.forEach(function(f, k) {
      if (!Array.isArray(f.agents) || !f.agents.every(isPoint))
        throw new Error('episode ' + e + ' frame ' + k + ': agents are not [x, y] points');
    });
  });
}

// Numbers: integers as such, others with `digits` decimals; anything else as JSON.
function fmt(v, digits) {
  if (typeof v === 'number') return Number.isInteger(v) ? String(v) : v.toFixed(digits);
  return typeof v === 'string' ? v : JSON.stringify(v);
}

function Player(root, record, index) {
  this.root = root;
  this.record = record;
  this.index = index;
  this.episode = 0;
  this.frame = 0;
  this.timer = null;
  this.build();
  this.selectEpisode(0);
}

Player.prototype.build = function() {
  var self = this;
  var root = this.root;
  root.textContent = '';
  var bar = html('div', {class: 'mf-controls'}, root);
  var label = html('label', {}, bar, 'episode ');
  this.select = html('select', {class: 'mf-episode'}, label);
  this.record.episodes.forEach(function(ep, e) {
    html(
        'option', {value: String(e)}, self.select,
        (e + 1) + ' (env ' + (ep.env !== undefined ? ep.env : e) + ', ' + ep.frames.length +
            ' frames)');
  });
  this.select.addEventListener('change', function() {
    self.pause();
    self.selectEpisode(Number(self.select.value));
  });
  this.button = html('button', {type: 'button', class: 'mf-play'}, bar, 'Play');
  this.button.addEventListener('click', function() {
    if (self.timer)
      self.pause();
    else
      self.play();
  });
  this.slider = html(
      'input', {type: 'range', class: 'mf-slider', min: '0', max: '0', value: '0', step: '1'}, bar);
  this.slider.addEventListener('input', function() {
    self.pause();
    self.draw(Number(self.slider.value));
  });
  this.counter = html('span', {class: 'mf-counter'}, bar, 'step 0 / 0');
  var speedLabel = html('label', {}, bar, 'speed ');
  this.speed = html('select', {class: 'mf-speed'}, speedLabel);
  [0.25, 0.5, 1, 2, 4].forEach(function(s) {
    var o = html('option', {value: String(s)}, self.speed, s + '×');
    if (s === 1) o.selected = true;
  });
  // Keys on the focused player: space plays / pauses, arrows step, Home / End jump.
  root.setAttribute('tabindex', '0');
  root.addEventListener('keydown', function(event) {
    if (event.target.tagName === 'SELECT' || event.target.tagName === 'INPUT') return;
    var last = self.record.episodes[self.episode].frames.length - 1;
    var to = {ArrowLeft: self.frame - 1, ArrowRight: self.frame + 1, Home: 0, End: last}[event.key];
    if (event.key === ' ') {
      if (self.timer)
        self.pause();
      else
        self.play();
    } else if (to !== undefined) {
      self.pause();
      self.draw(to);
    } else {
      return;
    }
    event.preventDefault();
  });

  var stage = html('div', {class: 'mf-stage'}, root);
  // Parsed as HTML, so the SVG namespace comes from the parser (no namespace URL in here).
  stage.innerHTML = '<svg class="mf-world" role="img"></svg>';
  this.svg = stage.firstChild;
  this.ns = this.svg.namespaceURI;
  var defs = this.el('defs', {}, this.svg);
  this.arrowId = 'mf-arrow-' + this.index;
  var marker = this.el(
      'marker', {
        id: this.arrowId,
        viewBox: '0 0 10 10',
        refX: '9',
        refY: '5',
        markerWidth: '5',
        markerHeight: '5',
        orient: 'auto-start-reverse'
      },
      defs);
  this.el('path', {d: 'M0,0 L10,5 L0,10 z', fill: '#555'}, marker);
  this.background = this.el('g', {class: 'mf-bg'}, this.svg);
  this.trails = this.el('g', {class: 'mf-trails'}, this.svg);
  this.edges = this.el('g', {class: 'mf-edges'}, this.svg);
  this.agents = this.el('g', {class: 'mf-agents'}, this.svg);
  this.info = html('div', {class: 'mf-info'}, stage);
  this.status = html('p', {class: 'mf-status'}, this.info);
  var table = html('table', {class: 'mf-agent-table'}, this.info);
  var head = html('tr', {}, html('thead', {}, table));
  var hasMessages = this.record.episodes.some(function(
      ep) { return ep.frames.some(function(f) { return Array.isArray(f.edges); }); });
  this.hasMessages = hasMessages;
  (hasMessages ? ['agent', 'x', 'y', 'action', 'symbol', 'hears'] : [
    'agent', 'x', 'y', 'action'
  ]).forEach(function(h) { html('th', {}, head, h); });
  this.tbody = html('tbody', {}, table);
  var legend = html('p', {class: 'mf-legend'}, this.info);
  legend.textContent = 'Landmarks: dot, dashed circles at 0.1 (covered) and 0.15 (τ); ' +
      'agents: radius 0.15, red outline = colliding (closer than 0.3)' +
      (hasMessages ?
           '; arrows j → i: agent i hears agent j, label m = the agent\'s message symbol' :
           '') +
      '.' +
      ' Keys (click the player first): space plays / pauses, ← → step, Home / End jump.';
};

Player.prototype.el = function(tag, attrs, parent, text) {
  var e = document.createElementNS(this.ns, tag);
  for (var k in attrs) e.setAttribute(k, attrs[k]);
  if (text !== undefined) e.textContent = text;
  if (parent) parent.appendChild(e);
  return e;
};

Player.prototype.selectEpisode = function(e) {
  this.episode = e;
  this.select.value = String(e);
  var ep = this.record.episodes[e];
  this.slider.max = String(ep.frames.length - 1);
  // The world box: every landmark and every agent position of the episode, padded.
  var minX = Infinity, minY = Infinity, maxX = -Infinity, maxY = -Infinity;
  function grow(p) {
    minX = Math.min(minX, p[0]);
    maxX = Math.max(maxX, p[0]);
    minY = Math.min(minY, p[1]);
    maxY = Math.max(maxY, p[1]);
  }
  ep.landmarks.forEach(grow);
  ep.frames.forEach(function(f) { f.agents.forEach(grow); });
  var pad = AGENT_R + 0.1;
  minX -= pad;
  minY -= pad;
  maxX += pad;
  maxY += pad;
  var w = maxX - minX, h = maxY - minY;
  var side = Math.max(w, h);  // square view, centred
  minX -= (side - w) / 2;
  minY -= (side - h) / 2;
  this.size = side;
  this.fontSize = side / 32;
  this.stroke = side / 400;
  // y up: world (x, y) is drawn at (x, -y).
  this.svg.setAttribute('viewBox', [minX, -(minY + side), side, side].join(' '));
  var bg = this.background;
  bg.textContent = '';
  this.el('rect', {x: minX, y: -(minY + side), width: side, height: side, class: 'mf-field'}, bg);
  // Grid lines every 0.5 world units.
  for (var gx = Math.ceil(minX * 2) / 2; gx <= minX + side; gx += 0.5)
    this.el(
        'line', {
          x1: gx,
          y1: -(minY + side),
          x2: gx,
          y2: -minY,
          class: gx === 0 ? 'mf-axis' : 'mf-grid',
          'stroke-width': this.stroke
        },
        bg);
  for (var gy = Math.ceil(minY * 2) / 2; gy <= minY + side; gy += 0.5)
    this.el(
        'line', {
          x1: minX,
          y1: -gy,
          x2: minX + side,
          y2: -gy,
          class: gy === 0 ? 'mf-axis' : 'mf-grid',
          'stroke-width': this.stroke
        },
        bg);
  var self = this;
  this.landmarkDots = [];
  ep.landmarks.forEach(function(p, l) {
    var g = self.el('g', {class: 'mf-landmark'}, bg);
    self.el(
        'circle', {
          cx: p[0],
          cy: -p[1],
          r: TAU_R,
          class: 'mf-tau',
          'stroke-width': self.stroke,
          'stroke-dasharray': [self.stroke * 4, self.stroke * 3]
        },
        g);
    self.el(
        'circle', {
          cx: p[0],
          cy: -p[1],
          r: COVERED_R,
          class: 'mf-covered',
          'stroke-width': self.stroke * 1.5,
          'stroke-dasharray': [self.stroke * 3, self.stroke * 2]
        },
        g);
    self.landmarkDots.push(
        self.el('circle', {cx: p[0], cy: -p[1], r: 0.03, class: 'mf-landmark-dot'}, g));
    self.el(
        'text', {
          x: p[0] + TAU_R * 0.75,
          y: -p[1] - TAU_R * 0.75,
          'font-size': self.fontSize * 0.8,
          class: 'mf-landmark-label'
        },
        g, 'L' + l);
  });
  this.draw(0);
};

// Draws frame k of the current episode.
Player.prototype.draw = function(k) {
  var ep = this.record.episodes[this.episode];
  k = Math.max(0, Math.min(ep.frames.length - 1, k));
  this.frame = k;
  var f = ep.frames[k];
  var self = this;
  var n = f.agents.length;

  var colliding = [];
  var collisions = 0;
  for (var a = 0; a < n; ++a) colliding.push(false);
  for (var i = 0; i < n; ++i)
    for (var j = i + 1; j < n; ++j) {
      var dx = f.agents[i][0] - f.agents[j][0], dy = f.agents[i][1] - f.agents[j][1];
      if (Math.sqrt(dx * dx + dy * dy) < COLLISION_D) {
        colliding[i] = colliding[j] = true;
        ++collisions;
      }
    }
  var covered = 0, coveredTau = 0;
  ep.landmarks.forEach(function(p, l) {
    var best = Infinity;
    f.agents.forEach(function(q) { best = Math.min(best, Math.hypot(p[0] - q[0], p[1] - q[1])); });
    if (best < COVERED_R) ++covered;
    if (best < TAU_R) ++coveredTau;
    self.landmarkDots[l].setAttribute(
        'class',
        'mf-landmark-dot' +
            (best < COVERED_R ? ' is-covered' :
                 best < TAU_R ? ' is-tau' :
                                ''));
  });

  // Trails: every agent's path up to this frame.
  this.trails.textContent = '';
  for (var t = 0; t < n; ++t) {
    var pts = [];
    for (var s = 0; s <= k; ++s) {
      var q = ep.frames[s].agents[t];
      if (q) pts.push(q[0] + ',' + (-q[1]));
    }
    this.el(
        'polyline', {
          points: pts.join(' '),
          stroke: COLOURS[t % COLOURS.length],
          'stroke-width': this.stroke * 1.5,
          class: 'mf-trail'
        },
        this.trails);
  }

  // Communication edges j -> i, offset sideways so both directions of a pair show.
  this.edges.textContent = '';
  var hears = [];
  for (var h = 0; h < n; ++h) hears.push([]);
  (Array.isArray(f.edges) ? f.edges : []).forEach(function(e) {
    var from = e[0], to = e[1];
    if (!(from in f.agents) || !(to in f.agents) || from === to) return;
    hears[to].push(from);
    var p = f.agents[from], q = f.agents[to];
    var ex = q[0] - p[0], ey = q[1] - p[1], len = Math.hypot(ex, ey);
    if (len < 2 * AGENT_R) return;
    var ux = ex / len, uy = ey / len, off = AGENT_R * 0.25;
    var x1 = p[0] + ux * AGENT_R - uy * off, y1 = p[1] + uy * AGENT_R + ux * off;
    var x2 = q[0] - ux * AGENT_R - uy * off, y2 = q[1] - uy * AGENT_R + ux * off;
    self.el(
        'line', {
          x1: x1,
          y1: -y1,
          x2: x2,
          y2: -y2,
          class: 'mf-edge',
          stroke: COLOURS[from % COLOURS.length],
          'stroke-width': self.stroke * 2.5,
          'marker-end': 'url(#' + self.arrowId + ')'
        },
        self.edges);
  });

  // Agents.
  this.agents.textContent = '';
  var symbols = Array.isArray(f.symbols) ? f.symbols : null;
  f.agents.forEach(function(p, a) {
    var g = self.el('g', {class: 'mf-agent' + (colliding[a] ? ' is-colliding' : '')}, self.agents);
    self.el(
        'circle', {
          cx: p[0],
          cy: -p[1],
          r: AGENT_R,
          fill: COLOURS[a % COLOURS.length],
          'stroke-width': colliding[a] ? self.stroke * 6 : self.stroke * 1.5
        },
        g);
    self.el(
        'text', {
          x: p[0],
          y: -p[1],
          'font-size': self.fontSize,
          class: 'mf-agent-label',
          'text-anchor': 'middle',
          'dominant-baseline': 'central'
        },
        g, String(a));
    if (symbols && a < symbols.length)
      self.el(
          'text', {
            x: p[0],
            y: -p[1] - AGENT_R - self.fontSize * 0.4,
            'font-size': self.fontSize * 0.9,
            class: 'mf-symbol',
            'text-anchor': 'middle'
          },
          g, 'm=' + fmt(symbols[a], 2));
  });

  // The table of agents.
  this.tbody.textContent = '';
  var actions = Array.isArray(f.actions) ? f.actions : [];
  f.agents.forEach(function(p, a) {
    var tr = html('tr', colliding[a] ? {class: 'is-colliding'} : {}, self.tbody);
    var td = html('td', {}, tr);
    html('span', {class: 'mf-swatch', style: 'background:' + COLOURS[a % COLOURS.length]}, td);
    td.appendChild(document.createTextNode(String(a) + (colliding[a] ? ' (collision)' : '')));
    html('td', {}, tr, p[0].toFixed(3));
    html('td', {}, tr, p[1].toFixed(3));
    html('td', {}, tr, a < actions.length ? JSON.stringify(actions[a]) : '—');
    if (self.hasMessages) {
      html('td', {}, tr, symbols && a < symbols.length ? fmt(symbols[a], 3) : '—');
      html('td', {}, tr, hears[a].length ? hears[a].join(', ') : '—');
    }
  });

  var stepName = f.step !== undefined ? ' (env step ' + f.step + ')' : '';
  this.counter.textContent = 'step ' + k + ' / ' + (ep.frames.length - 1);
  this.status.textContent = 'frame ' + k + stepName + ' · collisions ' + collisions +
      ' · landmarks covered ' + covered + ' / ' + ep.landmarks.length + ' (τ: ' + coveredTau + ')' +
      (Array.isArray(f.edges) ? ' · edges ' + f.edges.length : '');
  this.status.className = 'mf-status' + (collisions > 0 ? ' has-collision' : '');
  this.slider.value = String(k);
  this.root.setAttribute('data-frame', String(k));
  this.root.setAttribute('data-collisions', String(collisions));
};

Player.prototype.play = function() {
  var self = this;
  var ep = this.record.episodes[this.episode];
  if (this.frame >= ep.frames.length - 1) this.draw(0);
  this.button.textContent = 'Pause';
  function tick() {
    if (self.frame >= ep.frames.length - 1) {
      self.pause();
      return;
    }
    self.draw(self.frame + 1);
    self.timer = setTimeout(tick, 1000 / (FRAMES_PER_S * Number(self.speed.value)));
  }
  this.timer = setTimeout(tick, 1000 / (FRAMES_PER_S * Number(this.speed.value)));
};

Player.prototype.pause = function() {
  if (this.timer) clearTimeout(this.timer);
  this.timer = null;
  this.button.textContent = 'Play';
};

function start() {
  var players = [];
  var roots = document.querySelectorAll('.mf-player');
  for (var i = 0; i < roots.length; ++i) {
    var root = roots[i];
    try {
      var data = document.getElementById(root.getAttribute('data-replay'));
      if (!data)
        throw new Error('no replay data element \'' + root.getAttribute('data-replay') + '\'');
      var record = JSON.parse(data.textContent);
      check(record);
      players.push(new Player(root, record, i));
    } catch (err) {
      root.textContent = '';
      html('p', {class: 'mf-player-error'}, root, 'Cannot show this replay: ' + err.message);
      reportError('replay ' + i + ': ' + err.message);
    }
  }
  if (window.location.hash === '#autoplay') players.forEach(function(p) { p.play(); });
}

if (document.readyState === 'loading')
  document.addEventListener('DOMContentLoaded', start);
else
  start();
})();
