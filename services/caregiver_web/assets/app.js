// The caregiver app. Plain DOM: every text a person or a service wrote is
// set as text (textContent, option labels, values), never parsed as HTML.
'use strict';

const TOKEN_KEY = 'taaco.caregiver.token';
const USER_KEY = 'taaco.caregiver.user';

const DO = {
  ADAPTATION_DO_NOW: 'Do it now',
  ADAPTATION_DO_LATER: 'Do it later',
  ADAPTATION_REMIND: 'Remind the person',
  ADAPTATION_NO_ACTION: 'Leave it alone',
};
const DID = {
  ADAPTATION_DO_NOW: 'Did it now',
  ADAPTATION_DO_LATER: 'Put it off until later',
  ADAPTATION_REMIND: 'Reminded the person',
  ADAPTATION_NO_ACTION: 'Left it alone',
};
const ADAPTATIONS = Object.keys(DO);
const COMPONENT_WORDS = {
  COMPONENT_TYPE_ACTION: 'the action',
  COMPONENT_TYPE_ACTIVITY: 'the activity',
  COMPONENT_TYPE_OBJECT: 'the object',
  COMPONENT_TYPE_LOCATION: 'the place',
};
const VOCABULARY_LISTS = {
  COMPONENT_TYPE_ACTION: 'actionConcepts',
  COMPONENT_TYPE_ACTIVITY: 'activityConcepts',
  COMPONENT_TYPE_OBJECT: 'objectConcepts',
  COMPONENT_TYPE_LOCATION: 'locationConcepts',
};
// Request fields as the services name them, and the labels people read.
const FIELD_WORDS = {
  'task.action': 'Action',
  'task.activity': 'Activity',
  'task.objects': 'Objects',
  'task.locations': 'Places',
};

const account = {
  token: sessionStorage.getItem(TOKEN_KEY) || '',
  user: sessionStorage.getItem(USER_KEY) || '',
  users: [],
  vocabulary: null,
};
let uniqueCounter = 0;

// ---- Small DOM helpers -------------------------------------------------

function $(id) { return document.getElementById(id); }

// el('p', {class: 'x'}, 'text', child, ...): attributes are set as
// attributes, children appended (strings as text nodes).
function el(tag, attributes, ...children) {
  const node = document.createElement(tag);
  for (const [name, value] of Object.entries(attributes || {})) {
    if (value === false || value === null || value === undefined) continue;
    if (name === 'text') node.textContent = value;
    else if (name.startsWith('on')) node.addEventListener(name.slice(2), value);
    else node.setAttribute(name, value === true ? '' : String(value));
  }
  for (const child of children.flat()) {
    if (child === null || child === undefined || child === false) continue;
    node.append(typeof child === 'string' ? document.createTextNode(child)
                                          : child);
  }
  return node;
}

function uniqueId(prefix) { uniqueCounter += 1; return `${prefix}-${uniqueCounter}`; }

function clear(node) { node.replaceChildren(); return node; }

// Marks `node` as being filled by a new load; `current()` then says whether
// that load is still the latest (a page shown twice quickly fills once).
function startRender(node) {
  clear(node);
  const token = randomId();
  node.setAttribute('data-render', token);
  return () => node.getAttribute('data-render') === token;
}

function randomId() {
  const bytes = new Uint8Array(16);
  crypto.getRandomValues(bytes);
  return Array.from(bytes, (b) => b.toString(16).padStart(2, '0')).join('');
}

function percent(probability) { return `${Math.round(probability * 100)} %`; }

function when(timestamp) {
  if (!timestamp) return 'unknown time';
  const date = new Date(timestamp);
  return Number.isNaN(date.getTime()) ? 'unknown time' : date.toLocaleString();
}

function splitList(text) {
  return text.split(',').map((item) => item.trim()).filter((item) => item);
}

function taskWords(task) {
  const parts = [task.action || '(no action)'];
  if (task.activity) parts.push(`while ${task.activity}`);
  if (task.objects && task.objects.length) parts.push(`with ${task.objects.join(', ')}`);
  if (task.locations && task.locations.length) parts.push(`in ${task.locations.join(', ')}`);
  return parts.join(' ');
}

// ---- Status, errors, the API ------------------------------------------

function setStatus(text, busy) {
  const status = $('status');
  status.textContent = text || '';
  status.classList.toggle('busy', Boolean(busy));
}

function showAlert(text) {
  const alert = $('alert');
  alert.textContent = text || '';
  alert.hidden = !text;
}

class ApiError extends Error {
  constructor(code, message, field) {
    super(message);
    this.code = code;
    this.field = field || '';
  }
}

// The problem without the field it names ("must not be empty").
function problemOf(error) {
  const message = error.message || '';
  return error.field && message.startsWith(`${error.field}: `)
    ? message.slice(error.field.length + 2) : message;
}

// What a person reads for an error: words, never a status code.
function errorWords(error) {
  switch (error.code) {
    case 'UNAUTHENTICATED':
      return 'Your sign-in is not valid any more. Sign out and sign in again with a current token from your operator.';
    case 'PERMISSION_DENIED':
      return 'This sign-in may not see or change this person\'s information.';
    case 'NOT_FOUND':
      return 'That was not found. It may have been deleted, or it is not this person\'s.';
    case 'INVALID_ARGUMENT':
    case 'OUT_OF_RANGE':
      return `Please check what you entered: ${problemOf(error)}.`;
    case 'ALREADY_EXISTS':
      return 'This was already sent once with different content. Reload the page and try again.';
    case 'FAILED_PRECONDITION':
      return `This cannot be done right now: ${problemOf(error)}.`;
    case 'RESOURCE_EXHAUSTED':
      return 'Too much at once. Wait a moment and try again.';
    case 'UNAVAILABLE':
      return 'The robot\'s services cannot be reached right now. Try again in a minute.';
    case 'DEADLINE_EXCEEDED':
      return 'The robot\'s services took too long to answer. Try again.';
    default:
      return 'Something went wrong on the server. Try again; if it keeps happening, tell your operator.';
  }
}

async function api(method, request) {
  let response;
  try {
    response = await fetch(`api/v1/${method}`, {
      method: 'POST',
      headers: {
        'Content-Type': 'application/json',
        'Authorization': `Bearer ${account.token}`,
      },
      body: JSON.stringify(request),
      credentials: 'omit',
      cache: 'no-store',
    });
  } catch (networkError) {
    throw new ApiError('UNAVAILABLE', 'network');
  }
  let body = null;
  try { body = await response.json(); } catch (parseError) { body = null; }
  if (!response.ok) {
    const error = (body && body.error) || {};
    throw new ApiError(error.code || 'INTERNAL', error.message || '', error.field);
  }
  return body || {};
}

// Runs `work` with the status saying `doing` and `button` disabled; an
// error is shown in words (and returned as null).
async function busy(doing, button, work) {
  showAlert('');
  setStatus(doing, true);
  if (button) { button.disabled = true; button.setAttribute('aria-busy', 'true'); }
  try {
    const result = await work();
    setStatus('');
    return result;
  } catch (error) {
    setStatus('');
    if (error instanceof ApiError) {
      showAlert(errorWords(error));
      return null;
    }
    throw error;
  } finally {
    if (button) { button.disabled = false; button.removeAttribute('aria-busy'); }
  }
}

// ---- Signing in ------------------------------------------------------

function tokenClaims(token) {
  const parts = token.split('.');
  if (parts.length !== 3) return null;
  try {
    const base64 = parts[1].replace(/-/g, '+').replace(/_/g, '/');
    const padded = base64 + '='.repeat((4 - (base64.length % 4)) % 4);
    const text = new TextDecoder().decode(
      Uint8Array.from(atob(padded), (c) => c.charCodeAt(0)));
    const claims = JSON.parse(text);
    return claims && typeof claims === 'object' ? claims : null;
  } catch (error) {
    return null;
  }
}

function signInProblem(token) {
  const claims = tokenClaims(token);
  if (!claims) return 'This is not a sign-in token. Copy the whole token your operator gave you.';
  if (typeof claims.exp === 'number' && claims.exp * 1000 < Date.now()) {
    return 'This token has expired. Ask your operator for a new one.';
  }
  if (!Array.isArray(claims.users) || claims.users.length === 0) {
    return 'This token names no person to look after. Ask your operator for a caregiver token.';
  }
  return '';
}

function signIn(event) {
  event.preventDefault();
  const input = $('token');
  const token = input.value.trim();
  const problem = signInProblem(token);
  const error = $('token-error');
  error.textContent = problem;
  error.hidden = !problem;
  input.setAttribute('aria-invalid', problem ? 'true' : 'false');
  if (problem) { input.focus(); return; }
  input.value = '';
  account.token = token;
  sessionStorage.setItem(TOKEN_KEY, token);
  openAccount();
  if (location.hash === '#/decisions') route();
  else location.hash = '#/decisions';  // routed by hashchange
}

function signOut() {
  sessionStorage.removeItem(TOKEN_KEY);
  sessionStorage.removeItem(USER_KEY);
  account.token = '';
  account.user = '';
  account.users = [];
  account.vocabulary = null;
  for (const id of ['decision-list', 'feedback-list', 'model-info',
    'ask-answer', 'teach-result']) clear($(id));
  $('account').hidden = true;
  $('nav').hidden = true;
  showAlert('');
  setStatus('You are signed out.');
  if (location.hash === '#/signin') route();
  else location.hash = '#/signin';
}

function openAccount() {
  const claims = tokenClaims(account.token) || {};
  account.users = Array.isArray(claims.users) ? claims.users.map(String) : [];
  if (!account.users.includes(account.user)) account.user = account.users[0] || '';
  sessionStorage.setItem(USER_KEY, account.user);
  const select = clear($('person'));
  for (const user of account.users) {
    select.append(el('option', { value: user, selected: user === account.user }, user));
  }
  $('account').hidden = false;
  $('nav').hidden = false;
}

function choosePerson() {
  account.user = $('person').value;
  account.vocabulary = null;
  sessionStorage.setItem(USER_KEY, account.user);
  route();
}

// ---- Shared pieces: vocabulary, task fields, answers -------------------

async function vocabulary() {
  if (!account.vocabulary) {
    account.vocabulary = await api('FeedbackIngest/GetVocabulary', { userId: account.user });
  }
  return account.vocabulary;
}

function textField(id, label, hint, field) {
  const hintId = hint ? `${id}-hint` : null;
  const errorId = `${id}-error`;
  return el('div', { class: 'field' },
    el('label', { for: id }, label),
    hint ? el('p', { class: 'hint', id: hintId }, hint) : null,
    el('input', { id, type: 'text', autocomplete: 'off', 'data-field': field,
      'aria-describedby': [hintId, errorId].filter(Boolean).join(' ') }),
    el('p', { class: 'field-error', id: errorId, hidden: true }));
}

function taskFields(prefix) {
  return [
    textField(`${prefix}-action`, 'Action', 'What the robot does, e.g. "vacuuming the floor".', 'task.action'),
    textField(`${prefix}-activity`, 'Activity', 'What it is part of, e.g. "cleaning the house".', 'task.activity'),
    textField(`${prefix}-objects`, 'Objects', 'What it uses, separated by commas, e.g. "vacuum cleaner".', 'task.objects'),
    textField(`${prefix}-locations`, 'Places', 'Where, separated by commas, e.g. "living room".', 'task.locations'),
  ];
}

function readTask(prefix) {
  return {
    action: $(`${prefix}-action`).value.trim(),
    activity: $(`${prefix}-activity`).value.trim(),
    objects: splitList($(`${prefix}-objects`).value),
    locations: splitList($(`${prefix}-locations`).value),
  };
}

// The task's components a reason can be about, as [type, text] pairs.
function taskComponents(task) {
  const components = [];
  if (task.action) components.push(['COMPONENT_TYPE_ACTION', task.action]);
  if (task.activity) components.push(['COMPONENT_TYPE_ACTIVITY', task.activity]);
  for (const object of task.objects || []) components.push(['COMPONENT_TYPE_OBJECT', object]);
  for (const place of task.locations || []) components.push(['COMPONENT_TYPE_LOCATION', place]);
  return components;
}

function explanationWords(explanation) {
  if (explanation.sentence) return explanation.sentence;
  if (explanation.stateVariable) return explanation.stateVariable;
  const ref = explanation.conceptRef || {};
  return `${ref.component || ''} ${ref.conceptText || ''}`.trim();
}

function modelWords(answer) {
  if (answer.modelSource === 'MODEL_SOURCE_PRIOR') {
    return `the shared starting model (version ${answer.modelVersion})`;
  }
  return `this person's own model (version ${answer.modelVersion})`;
}

function sureness(answer) {
  const chosen = (answer.probabilities || []).find((p) => p.adaptation === answer.adaptation);
  return chosen ? percent(chosen.probability) : 'unknown';
}

function answerDetails(answer) {
  const why = (answer.explanations || []).map((e) => el('li', {}, explanationWords(e)));
  return el('dl', {},
    el('dt', {}, 'How sure'), el('dd', {}, sureness(answer),
      answer.conservative ? ' (unsure, so it reminds instead of acting)' : '',
      answer.usedEstimatedScores ? ' (parts of this task were new to it)' : ''),
    el('dt', {}, 'Why'), el('dd', {}, why.length ? el('ul', {}, why) : 'no reason given'),
    el('dt', {}, 'Model'), el('dd', {}, modelWords(answer)));
}

function stateFacts(state) {
  const variables = (state && state.variables) || [];
  const facts = variables.filter((v) => v.value).map((v) => v.name);
  return facts.length ? facts.join('; ') : 'nothing special';
}

// Waits until the model has learned from new feedback (or a training was
// held back); `before` is the ModelInfo from before the feedback.
function newestVersion(info) {
  const candidate = info.latestCandidate || {};
  return Math.max(Number(info.modelVersion || 0), Number(candidate.version || 0));
}

async function waitForLearning(before) {
  const deadline = Date.now() + 180000;
  while (Date.now() < deadline) {
    await new Promise((resolve) => setTimeout(resolve, 1000));
    const info = await api('Personalization/GetModelInfo', { userId: account.user });
    // A new version, served or held back by the promotion check.
    if (!info.trainingInProgress && newestVersion(info) > newestVersion(before)) {
      return info;
    }
    if (!info.trainingInProgress && info.lastTrainingError &&
        info.lastTrainingError !== before.lastTrainingError) {
      return info;
    }
  }
  return null;
}

function learningOutcome(info) {
  if (!info) return el('p', { class: 'notice' }, 'The robot has not finished learning yet. Look at the Model page later.');
  const candidate = info.latestCandidate || {};
  if (candidate.version && !candidate.promoted && candidate.rejectionReason) {
    return el('p', { class: 'notice' },
      `The robot learned a new version but keeps using the previous one: ${candidate.rejectionReason}.`);
  }
  if (info.lastTrainingError && !candidate.version) {
    return el('p', { class: 'notice' }, 'The robot could not learn from this yet; it will try again.');
  }
  return el('p', { class: 'notice' }, `The robot has learned it: model version ${info.modelVersion}.`);
}

// ---- Reasons chooser (corrections and teaching) ------------------------

// A control to pick reasons: a component of the task and a concept of the
// vocabulary, or a new concept typed in. `getTask` gives the current task.
function reasonsChooser(getTask, vocab, initial) {
  const chosen = [];  // {componentType, component, conceptText, isNew}
  const list = el('ul', { class: 'chosen', 'aria-label': 'Reasons chosen' });
  const componentId = uniqueId('reason-component');
  const conceptId = uniqueId('reason-concept');
  const listId = uniqueId('reason-concepts');
  const componentSelect = el('select', { id: componentId });
  const conceptInput = el('input', { id: conceptId, type: 'text', list: listId,
    autocomplete: 'off' });
  const datalist = el('datalist', { id: listId });

  function refreshComponents() {
    const current = componentSelect.value;
    clear(componentSelect);
    for (const [type, text] of taskComponents(getTask())) {
      const value = JSON.stringify([type, text]);
      componentSelect.append(el('option', { value, selected: value === current },
        `${COMPONENT_WORDS[type]}: ${text}`));
    }
    refreshConcepts();
  }
  function refreshConcepts() {
    clear(datalist);
    if (!componentSelect.value) return;
    const [type] = JSON.parse(componentSelect.value);
    for (const concept of vocab[VOCABULARY_LISTS[type]] || []) {
      datalist.append(el('option', { value: concept }));
    }
  }
  function render() {
    clear(list);
    chosen.forEach((reason, index) => {
      list.append(el('li', {},
        `${reason.component} ${reason.conceptText}${reason.isNew ? ' (new reason)' : ''} `,
        el('button', { type: 'button', class: 'secondary',
          'aria-label': `Remove the reason ${reason.component} ${reason.conceptText}`,
          onclick: () => { chosen.splice(index, 1); render(); } }, 'Remove')));
    });
  }
  function add(reason) {
    if (!chosen.some((r) => r.component === reason.component && r.conceptText === reason.conceptText)) {
      chosen.push(reason);
      render();
    }
  }
  for (const reason of initial || []) add(reason);
  componentSelect.addEventListener('focus', refreshComponents);
  componentSelect.addEventListener('change', refreshConcepts);
  const addButton = el('button', { type: 'button', class: 'secondary', onclick: () => {
    refreshComponents();
    const text = conceptInput.value.trim();
    if (!componentSelect.value || !text) { conceptInput.focus(); return; }
    const [type, component] = JSON.parse(componentSelect.value);
    const known = (vocab[VOCABULARY_LISTS[type]] || []).includes(text);
    add({ componentType: type, component, conceptText: text, isNew: !known });
    conceptInput.value = '';
  } }, 'Add this reason');
  const node = el('div', {},
    el('div', { class: 'reason-row' },
      el('div', { class: 'field' }, el('label', { for: componentId }, 'About'), componentSelect),
      el('div', { class: 'field' }, el('label', { for: conceptId }, 'Reason'),
        el('p', { class: 'hint' }, 'Pick one from the list or type your own, e.g. "is very noisy".'),
        conceptInput, datalist),
      addButton),
    list);
  refreshComponents();
  return {
    node,
    refresh: refreshComponents,
    explanations: () => chosen.map((r) => ({ componentType: r.componentType,
      component: r.component, conceptText: r.conceptText })),
    newConcepts: () => chosen.filter((r) => r.isNew).map((r) => ({
      componentType: r.componentType, conceptText: r.conceptText })),
  };
}

function adaptationRadios(name, legend, checked) {
  return el('fieldset', {},
    el('legend', {}, legend),
    ADAPTATIONS.map((adaptation) => el('label', { class: 'check' },
      el('input', { type: 'radio', name, value: adaptation, checked: adaptation === checked }),
      DO[adaptation])));
}

// ---- Decisions ---------------------------------------------------------

async function showDecisions() {
  const list = $('decision-list');
  const current = startRender(list);
  const listed = await busy('Loading the robot\'s decisions…', $('decisions-refresh'),
    () => api('Personalization/ListDecisions', { userId: account.user, pageSize: 20 }));
  if (!listed || !current()) return;
  const decisions = listed.decisions || [];
  if (!decisions.length) {
    list.append(el('li', { class: 'card' }, 'The robot has made no decisions for this person yet. ',
      el('a', { href: '#/ask' }, 'Ask what it would do'), ' instead.'));
    return;
  }
  for (const decision of decisions) list.append(decisionCard(decision));
}

function decisionCard(decision) {
  const answer = decision.answer || {};
  const corrected = (decision.correctionFeedbackIds || []).length > 0;
  const titleId = uniqueId('decision');
  const card = el('li', { class: 'card', 'aria-labelledby': titleId, 'data-decision': decision.decisionId });
  const correctButton = el('button', { type: 'button', 'aria-expanded': 'false' },
    'This was wrong: correct it');
  const correctionArea = el('div', { hidden: true });
  correctButton.addEventListener('click', async () => {
    const open = correctionArea.hidden;
    correctionArea.hidden = !open;
    correctButton.setAttribute('aria-expanded', String(open));
    if (open && !correctionArea.firstChild) {
      const vocab = await busy('Loading reasons…', correctButton, vocabulary);
      if (vocab) correctionArea.append(correctionForm(decision, vocab));
    }
  });
  card.append(
    el('h2', { id: titleId }, taskWords(decision.task || {}),
      corrected ? el('span', { class: 'badge' }, 'corrected') : null),
    el('dl', {},
      el('dt', {}, 'When'), el('dd', {}, when(decision.decidedAt)),
      el('dt', {}, 'Asked by'), el('dd', {}, decision.callerSubject || 'unknown'),
      el('dt', {}, 'Situation'), el('dd', {}, stateFacts(decision.state)),
      el('dt', {}, 'What it did'), el('dd', { class: 'did' }, DID[answer.adaptation] || 'unknown')),
    answerDetails(answer),
    correctButton, correctionArea);
  return card;
}

function correctionForm(decision, vocab) {
  const name = uniqueId('wanted');
  const facts = ((decision.state && decision.state.variables) || []).filter((v) => v.value);
  const explained = ((decision.answer && decision.answer.explanations) || [])
    .filter((e) => e.conceptRef);
  const reasons = reasonsChooser(() => decision.task || {}, vocab);
  const result = el('div', {});
  const submit = el('button', { type: 'submit' }, 'Send the correction');
  const form = el('form', { novalidate: true },
    adaptationRadios(name, 'What did the person want?', ''),
    el('fieldset', {}, el('legend', {}, 'What about the situation mattered?'),
      facts.length ? facts.map((fact) => el('label', { class: 'check' },
        el('input', { type: 'checkbox', 'data-condition': fact.name }), fact.name))
        : el('p', {}, 'Nothing special was true at the time.')),
    el('fieldset', {}, el('legend', {}, 'Why? Tick the reasons that mattered, or add your own'),
      explained.map((e) => el('label', { class: 'check' },
        el('input', { type: 'checkbox', 'data-reason': JSON.stringify(e.conceptRef) }),
        explanationWords(e))),
      reasons.node),
    el('p', { class: 'field-error', hidden: true }),
    submit, result);
  form.addEventListener('submit', async (event) => {
    event.preventDefault();
    const wanted = form.querySelector(`input[name="${name}"]:checked`);
    const problem = form.querySelector('.field-error');
    problem.hidden = Boolean(wanted);
    problem.textContent = wanted ? '' : 'Choose what the person wanted.';
    if (!wanted) return;
    const explanations = Array.from(form.querySelectorAll('input[data-reason]:checked'),
      (box) => JSON.parse(box.getAttribute('data-reason'))).concat(reasons.explanations());
    const request = {
      userId: account.user,
      decisionId: decision.decisionId,
      adaptation: wanted.value,
      conditions: Array.from(form.querySelectorAll('input[data-condition]:checked'),
        (box) => box.getAttribute('data-condition')),
      explanations,
      newConcepts: reasons.newConcepts(),
      clientRequestId: `web-${randomId()}`,
    };
    const outcome = await busy('Sending the correction…', submit, async () => {
      const before = await api('Personalization/GetModelInfo', { userId: account.user });
      await api('FeedbackIngest/CorrectDecision', request);
      account.vocabulary = null;
      setStatus('Thank you. The robot is learning from this…', true);
      const info = await waitForLearning(before);
      const again = await api('Personalization/Predict', { userId: account.user,
        task: decision.task, state: decision.state, numExplanations: 3 });
      return { info, again };
    });
    if (!outcome) return;
    clear(result).append(learningOutcome(outcome.info),
      el('div', { class: 'answer', 'aria-live': 'polite' },
        el('p', {}, 'Asked again now, the robot would:'),
        el('p', { class: 'what' }, DO[outcome.again.adaptation] || 'unknown'),
        answerDetails(outcome.again)));
    submit.disabled = true;
    submit.textContent = 'Correction sent';
  });
  return form;
}

// ---- What if -----------------------------------------------------------

async function showAsk() {
  const state = $('ask-state');
  const current = startRender(state);
  const vocab = await busy('Loading…', null, vocabulary);
  if (!vocab || !current()) return;
  for (const variable of vocab.stateVariables || []) {
    state.append(el('label', { class: 'check' },
      el('input', { type: 'checkbox', 'data-variable': variable }), variable));
  }
  if (!(vocab.stateVariables || []).length) state.append(el('p', {}, 'This person has no situations described yet.'));
}

async function ask(event) {
  event.preventDefault();
  clearFieldErrors($('ask-form'));
  const request = {
    userId: account.user,
    task: readTask('ask'),
    state: { variables: Array.from($('ask-state').querySelectorAll('input[data-variable]'),
      (box) => ({ name: box.getAttribute('data-variable'), value: box.checked })) },
    numExplanations: 3,
  };
  const button = $('ask-form').querySelector('button[type="submit"]');
  const answer = await busyWithFields('Asking the robot…', button, $('ask-form'),
    () => api('Personalization/Predict', request));
  const area = clear($('ask-answer'));
  if (!answer) return;
  area.append(el('div', { class: 'answer', tabindex: '-1' },
    el('p', {}, 'The robot would:'),
    el('p', { class: 'what' }, DO[answer.adaptation] || 'unknown'),
    answerDetails(answer)));
  area.firstChild.focus();
}

// ---- Field errors ------------------------------------------------------

function clearFieldErrors(form) {
  for (const input of form.querySelectorAll('[aria-invalid="true"]')) input.setAttribute('aria-invalid', 'false');
  for (const error of form.querySelectorAll('.field-error')) { error.textContent = ''; error.hidden = true; }
}

// Puts an INVALID_ARGUMENT next to the input of the field it names;
// true if there was one.
function showFieldError(form, error) {
  if (!(error instanceof ApiError) || error.code !== 'INVALID_ARGUMENT' || !error.field) return false;
  const base = error.field.replace(/\[\d+\]/g, '');
  let input = form.querySelector(`[data-field="${CSS.escape(base)}"]`);
  let slot = input ? $(`${input.id}-error`) : null;
  const level = /^preferences\[(\d+)\]/.exec(error.field);
  if (!slot && level) slot = form.querySelector(`[data-level-error="${level[1]}"]`);
  if (!slot) return false;
  const label = FIELD_WORDS[base] ? `${FIELD_WORDS[base]}: ` : '';
  slot.textContent = `${label}${problemOf(error)}`;
  slot.hidden = false;
  if (input) { input.setAttribute('aria-invalid', 'true'); input.focus(); }
  return true;
}

async function busyWithFields(doing, button, form, work) {
  let fieldError = null;
  const result = await busy(doing, button, async () => {
    try { return await work(); } catch (error) {
      if (showFieldError(form, error)) { fieldError = error; return null; }
      throw error;
    }
  });
  if (fieldError) showAlert('Please correct the marked field.');
  return result;
}

// ---- Teaching ----------------------------------------------------------

const teach = { levels: [], vocab: null };

function levelBlock(index, withConditions) {
  const name = uniqueId('level-adaptation');
  const reasons = reasonsChooser(() => readTask('teach'), teach.vocab);
  const conditions = withConditions
    ? el('fieldset', {}, el('legend', {}, 'When any of these is true'),
      (teach.vocab.stateVariables || []).map((variable) => el('label', { class: 'check' },
        el('input', { type: 'checkbox', 'data-condition': variable }), variable)))
    : null;
  const node = el('fieldset', { class: 'level' },
    el('legend', {}, withConditions ? 'A situation where it is different' : 'Usually'),
    conditions,
    adaptationRadios(name, 'What should the robot do?', withConditions ? '' : 'ADAPTATION_DO_NOW'),
    el('fieldset', {}, el('legend', {}, 'Why'), reasons.node),
    el('p', { class: 'field-error', 'data-level-error': String(index), hidden: true }));
  return {
    node,
    withConditions,
    refresh: reasons.refresh,
    read: () => {
      const checked = node.querySelector(`input[name="${name}"]:checked`);
      return {
        adaptation: checked ? checked.value : 'ADAPTATION_UNSPECIFIED',
        conditions: Array.from(node.querySelectorAll('input[data-condition]:checked'),
          (box) => box.getAttribute('data-condition')),
        explanations: reasons.explanations(),
        newConcepts: reasons.newConcepts(),
      };
    },
  };
}

// Levels with conditions come first (the services read them in order), the
// usual one last.
function renderLevels() {
  const area = clear($('teach-levels'));
  const ordered = teach.levels.filter((l) => l.withConditions).concat(teach.levels.filter((l) => !l.withConditions));
  ordered.forEach((level, index) => {
    level.node.querySelector('[data-level-error]').setAttribute('data-level-error', String(index));
    area.append(level.node);
  });
  teach.levels = ordered;
}

async function showTeach() {
  if (!teach.vocab || teach.user !== account.user) {
    const vocab = await busy('Loading…', null, vocabulary);
    if (!vocab) return;
    teach.vocab = vocab;
    teach.user = account.user;
    resetLevels();
  }
  showQuestions();
}

function resetLevels() {
  teach.levels = [levelBlock(0, false)];
  renderLevels();
}

function taskKey(task) {
  return JSON.stringify([task.action || '', task.activity || '', task.objects || [], task.locations || []]);
}

// The robot's own questions: the tasks it knows of for this person (from
// the feedback and its decisions) that it is least sure how to handle.
async function showQuestions() {
  const box = $('questions-box');
  const list = $('questions');
  const current = startRender(list);
  let suggested = null;
  try {
    const [feedback, decisions] = await Promise.all([
      api('FeedbackIngest/ListFeedback', { userId: account.user, pageSize: 100 }),
      api('Personalization/ListDecisions', { userId: account.user, pageSize: 50 }),
    ]);
    const candidates = new Map();
    for (const task of (decisions.decisions || []).map((d) => d.task)
      .concat((feedback.feedback || []).map((f) => f.task))) {
      if (task && task.action && candidates.size < 64) candidates.set(taskKey(task), task);
    }
    if (candidates.size) {
      suggested = await api('Personalization/SuggestQuestions',
        { userId: account.user, candidates: Array.from(candidates.values()), k: 3 });
    }
  } catch (error) {
    suggested = null;  // the page works without them
  }
  if (!current()) return;
  const questions = (suggested && suggested.questions) || [];
  box.hidden = questions.length === 0;
  for (const question of questions) {
    const fact = ((question.state && question.state.variables) || []).find((v) => v.value);
    const between = (question.unsureBetween || []).map((p) => DO[p.adaptation] || '?');
    const answer = el('button', { type: 'button', class: 'secondary' }, 'Answer this');
    answer.addEventListener('click', () => answerQuestion(question.task, fact ? fact.name : ''));
    list.append(el('li', { class: 'card', 'data-question': String(question.candidate) },
      el('h3', {}, taskWords(question.task || {})),
      el('p', {}, fact ? `When ${fact.name}: ` : 'Usually: ',
        `it cannot tell whether to ${between.join(' or ').toLowerCase()}.`),
      answer));
  }
}

// Fills the form with the question's task, and the situation it asks about
// as a level of its own.
function answerQuestion(task, fact) {
  $('teach-action').value = task.action || '';
  $('teach-activity').value = task.activity || '';
  $('teach-objects').value = (task.objects || []).join(', ');
  $('teach-locations').value = (task.locations || []).join(', ');
  resetLevels();
  teach.levels.forEach((level) => level.refresh());
  if (fact) {
    const level = levelBlock(1, true);
    teach.levels.push(level);
    renderLevels();
    const box = Array.from(level.node.querySelectorAll('input[data-condition]'))
      .find((input) => input.getAttribute('data-condition') === fact);
    if (box) box.checked = true;
  }
  $('teach-action').focus();
}

async function submitTeaching(event) {
  event.preventDefault();
  const form = $('teach-form');
  clearFieldErrors(form);
  const levels = teach.levels.map((level) => level.read());
  const newConcepts = [];
  for (const level of levels) {
    for (const concept of level.newConcepts) {
      if (!newConcepts.some((c) => c.componentType === concept.componentType && c.conceptText === concept.conceptText)) newConcepts.push(concept);
    }
    delete level.newConcepts;
  }
  const request = {
    userId: account.user,
    clientRequestId: `web-${randomId()}`,
    task: readTask('teach'),
    preferences: levels,
    newConcepts,
  };
  const button = form.querySelector('button[type="submit"]');
  const outcome = await busyWithFields('Saving…', button, form, async () => {
    const before = await api('Personalization/GetModelInfo', { userId: account.user });
    await api('FeedbackIngest/SubmitFeedback', request);
    account.vocabulary = null;
    setStatus('Saved. The robot is learning from this…', true);
    return { info: await waitForLearning(before) };
  });
  if (!outcome) return;
  clear($('teach-result')).append(el('p', { class: 'notice' }, 'The preference is saved.'),
    learningOutcome(outcome.info));
}

// ---- Feedback ----------------------------------------------------------

function levelWords(level) {
  const parts = [DO[level.adaptation] || 'unknown'];
  if ((level.conditions || []).length) parts.push(`when ${level.conditions.join(' or ')}`);
  const why = (level.explanations || []).map((e) => `${e.component} ${e.conceptText}`);
  if (why.length) parts.push(`because ${why.join('; ')}`);
  return parts.join(' ');
}

async function showFeedback() {
  const list = $('feedback-list');
  const current = startRender(list);
  const listed = await busy('Loading what the robot was told…', null,
    () => api('FeedbackIngest/ListFeedback', { userId: account.user, pageSize: 100 }));
  if (!listed || !current()) return;
  const records = (listed.feedback || []).slice().reverse();  // newest first
  if (!records.length) {
    list.append(el('li', { class: 'card' }, 'Nothing yet. ', el('a', { href: '#/teach' }, 'Teach a preference'), '.'));
    return;
  }
  for (const record of records) {
    const titleId = uniqueId('feedback');
    const card = el('li', { class: 'card', 'aria-labelledby': titleId, 'data-feedback': record.feedbackId });
    const actions = el('div', {});
    const remove = el('button', { type: 'button', class: 'danger' }, 'Delete');
    remove.addEventListener('click', () => {
      const yes = el('button', { type: 'button', class: 'danger' }, 'Yes, delete it');
      const no = el('button', { type: 'button', class: 'secondary' }, 'Keep it');
      clear(actions).append(el('p', {}, 'Delete this? The robot will learn again without it.'), yes, no);
      no.addEventListener('click', () => { clear(actions).append(remove); remove.focus(); });
      yes.addEventListener('click', async () => {
        const done = await busy('Deleting…', yes, () => api('FeedbackIngest/DeleteFeedback',
          { userId: account.user, feedbackId: record.feedbackId }));
        if (done) { card.remove(); setStatus('Deleted. The robot will learn again without it.'); }
      });
      yes.focus();
    });
    actions.append(remove);
    card.append(
      el('h2', { id: titleId }, taskWords(record.task || {}),
        record.decisionId ? el('span', { class: 'badge' }, 'correction') : null),
      el('p', { class: 'hint' }, `Told ${when(record.receivedAt)}`),
      el('ul', {}, (record.preferences || []).map((level) => el('li', {}, levelWords(level)))),
      actions);
    list.append(card);
  }
}

// ---- Model -------------------------------------------------------------

async function showModel() {
  const area = $('model-info');
  const current = startRender(area);
  const loaded = await busy('Loading…', null, async () => ({
    info: await api('Personalization/GetModelInfo', { userId: account.user }),
    consent: await api('FeedbackIngest/GetPriorConsent', { userId: account.user }),
  }));
  if (!loaded || !current()) return;
  const { info, consent } = loaded;
  const rows = [];
  if (Number(info.modelVersion) > 0) {
    rows.push(el('dt', {}, 'The robot uses'), el('dd', { id: 'model-source' }, `this person's own model, version ${info.modelVersion}`));
    rows.push(el('dt', {}, 'Learned'), el('dd', {}, `${when(info.lastTrained)}, from ${info.feedbackCount} pieces of feedback`));
  } else {
    rows.push(el('dt', {}, 'The robot uses'), el('dd', { id: 'model-source' },
      'the shared starting model (this person has no model of their own yet)'));
  }
  if (info.trainingInProgress) rows.push(el('dt', {}, 'Now'), el('dd', {}, 'learning from new feedback…'));
  if (info.pinned) rows.push(el('dt', {}, 'Kept'), el('dd', {}, 'at this version by a rollback; new feedback is kept but not used until you apply it.'));
  const candidate = info.latestCandidate || {};
  if (candidate.version && !candidate.promoted) {
    rows.push(el('dt', {}, 'Held back'), el('dd', {}, `version ${candidate.version}: ${candidate.rejectionReason || 'not checked yet'}`));
  }
  if (info.lastTrainingError) {
    rows.push(el('dt', {}, 'Problems'), el('dd', {},
      `the last training failed (${info.failedTrainingAttempts} attempts, ${when(info.lastTrainingErrorTime)}); it is retried.`));
  }
  area.append(el('dl', { class: 'card' }, rows));
  if (info.pinned) {
    const apply = el('button', { type: 'button' }, 'Apply the new feedback');
    apply.addEventListener('click', async () => {
      if (await busy('Learning…', apply, () => api('Personalization/UnpinModel', { userId: account.user, wait: true }))) showModel();
    });
    area.append(apply);
  }
  const consentBox = $('consent');
  consentBox.checked = Boolean(consent.contribute);
}

async function setConsent() {
  const box = $('consent');
  const wanted = box.checked;
  const done = await busy('Saving…', box, () => api('FeedbackIngest/SetPriorConsent',
    { userId: account.user, contribute: wanted }));
  if (!done) { box.checked = !wanted; return; }
  setStatus(wanted ? 'Saved: this person\'s feedback may help the starting model.'
    : 'Saved: this person\'s feedback is left out of the starting model.');
}

// ---- Pages -------------------------------------------------------------

const PAGES = {
  signin: null,
  decisions: showDecisions,
  ask: showAsk,
  teach: showTeach,
  feedback: showFeedback,
  model: showModel,
};

function route() {
  if (location.hash && !location.hash.startsWith('#/')) return;  // the skip link
  let page = (location.hash || '').slice(2) || 'decisions';
  if (!(page in PAGES)) page = 'decisions';
  if (!account.token) page = 'signin';
  else if (page === 'signin') page = 'decisions';
  for (const name of Object.keys(PAGES)) $(`page-${name}`).hidden = name !== page;
  for (const link of document.querySelectorAll('#nav a')) {
    if (link.getAttribute('href') === `#/${page}`) link.setAttribute('aria-current', 'page');
    else link.removeAttribute('aria-current');
  }
  document.title = `${$(`page-${page}`).querySelector('h1').textContent} · Robot helper`;
  showAlert('');
  if (PAGES[page]) PAGES[page]();
}

function init() {
  for (const container of document.querySelectorAll('[data-task-fields]')) {
    container.append(...taskFields(container.getAttribute('data-task-fields')));
  }
  $('signin-form').addEventListener('submit', signIn);
  $('sign-out').addEventListener('click', signOut);
  $('person').addEventListener('change', choosePerson);
  $('decisions-refresh').addEventListener('click', showDecisions);
  $('ask-form').addEventListener('submit', ask);
  $('teach-form').addEventListener('submit', submitTeaching);
  $('teach-add-level').addEventListener('click', () => {
    if (!teach.vocab) return;
    teach.levels.push(levelBlock(teach.levels.length, true));
    renderLevels();
  });
  // The reasons' "About" lists follow the task as it is typed.
  for (const field of ['action', 'activity', 'objects', 'locations']) {
    $(`teach-${field}`).addEventListener('change', () => teach.levels.forEach((level) => level.refresh()));
  }
  $('consent').addEventListener('change', setConsent);
  window.addEventListener('hashchange', route);
  if (account.token && !signInProblem(account.token)) openAccount();
  else { account.token = ''; sessionStorage.removeItem(TOKEN_KEY); }
  route();
}

document.addEventListener('DOMContentLoaded', init);
