#!/usr/bin/python3
"""Exploratory held-out emulation of the TBM pipeline (see README.md; not the product)."""
import argparse, csv, json
import numpy as np
from sklearn.svm import SVC

CHANNELS = ['tau%d' % j for j in range(1, 8)] + ['fx', 'fy', 'fz', 'mx', 'my', 'mz']
CLASSES = {'none': 0, 'task_contact': 1, 'control_contact': 2, 'collision': 3}


def load(data, features):
    manifest = json.load(open(data + '/manifest.json'))
    recs = {}
    for m in manifest['recordings']:
        rows = list(csv.DictReader(l for l in open(data + '/' + m['file']) if not l.startswith('#')))
        r = dict(kind=m['kind'], split=m['split'])
        r['t'] = np.array([float(x['t']) for x in rows])
        r['S'] = np.array([[float(x[c]) for c in CHANNELS] for x in rows])
        r['ev'] = np.array([int(x.get('event') or 0) for x in rows])
        r['lab'] = np.array([x.get('label', '') for x in rows])
        r['cf'] = np.array([float(x.get('contact_force') or 0) for x in rows])
        r['F'] = np.loadtxt(features + '/' + m['file'], delimiter=',', skiprows=1)
        recs[m['file']] = r
    return recs


def label(recs, k, gap=50):
    free = np.vstack([r['S'] for r in recs.values() if r['kind'] == 'free_air' and r['split'] == 'train'])
    mu, sd = free.mean(0), free.std(0)
    for r in recs.values():
        flag = (np.abs(r['S'] - mu) > k * sd).any(1)
        off = flag.copy()
        idx = np.flatnonzero(flag)
        for a, b in zip(idx[:-1], idx[1:]):
            if 1 < b - a < gap:
                off[a:b] = True
        on = np.zeros_like(flag)
        last = -10**9
        for i, f in enumerate(flag):
            last = i if f else last
            on[i] = i - last < gap
        r['ti'] = np.searchsorted(r['t'], r['F'][:, 0] - 1e-9)  # sample of each window's end
        r['off'], r['on'] = off[r['ti']], on[r['ti']]
        wl = np.full(len(r['ti']), -1)
        for j, i in enumerate(r['ti']):
            if r['lab'][i] in CLASSES:
                wl[j] = CLASSES[r['lab'][i]]
            elif r['ev'][i] > 0:
                wl[j] = CLASSES.get(r['kind'], -1)
            else:
                wl[j] = 0
        r['wl'] = wl


def training_windows(recs, stride, horizon):
    X, y = [], []
    for r in recs.values():
        if r['split'] != 'train':
            continue
        ev, t = r['ev'][r['ti']], r['t'][r['ti']]
        start = {e: t[np.flatnonzero(ev == e)[0]] for e in set(ev[ev > 0])}
        early = np.array([horizon <= 0 or ev[j] == 0 or t[j] - start[ev[j]] <= horizon for j in range(len(ev))])
        keep = r['off'] & (r['wl'] >= 0) & (~np.isin(r['wl'], [1, 2]) | early)
        sel = np.flatnonzero(keep)[::stride]
        X.append(r['F'][sel, 1:])
        y.append(r['wl'][sel])
    return np.vstack(X), np.concatenate(y)


def score(recs, clf, lo, span, window):
    first = {1: 0, 2: 0}; vote = {1: 0, 2: 0}; n = {1: 0, 2: 0}
    for r in recs.values():
        if r['split'] != 'test' or r['kind'] not in ('task_contact', 'control_contact', 'mixed'):
            continue
        P = np.zeros(len(r['on']), int)
        if r['on'].any():
            P[r['on']] = clf.predict((r['F'][r['on']][:, 1:] - lo) / span)
        ev = r['ev'][r['ti']]
        for e in set(ev[ev > 0]):
            sel = np.flatnonzero(ev == e)
            truth = [CLASSES.get(r['lab'][r['ti'][i]], -1) for i in sel]
            truth = [c for c in truth if c > 0]
            c = max(set(truth), key=truth.count) if truth else -1
            if c not in (1, 2):
                continue
            n[c] += 1
            verdicts = [P[i] for i in sel if P[i] > 0]
            first[c] += bool(verdicts) and verdicts[0] == c
            onset = next((i for i in sel if r['cf'][r['ti'][i]] > 1.0), sel[0])
            t0 = r['t'][r['ti'][onset]]
            upto = [P[i] for i in sel if P[i] > 0 and r['t'][r['ti'][i]] <= t0 + window]
            vote[c] += bool(upto) and max(set(upto), key=upto.count) == c
    bal = lambda d: (d[1] / n[1] + d[2] / n[2]) / 2
    return 'first %.1f %% (task %d/%d, control %d/%d)  vote to onset+%.1fs %.1f %% (%d, %d)' % (
        100 * bal(first), first[1], n[1], first[2], n[2], window, 100 * bal(vote), vote[1], vote[2])


def main():
    a = argparse.ArgumentParser(description=__doc__)
    a.add_argument('--data', required=True)
    a.add_argument('--features', required=True)
    a.add_argument('--k', type=float, default=8.0)
    a.add_argument('--horizon', type=float, default=0.0, help='task/control windows from the first S s of each contact (0: all)')
    a.add_argument('--stride', type=int, default=10)
    a.add_argument('--cells', default='3:-5,3:-3,-1:-1', help='log2C:log2gamma,...')
    a.add_argument('--window', type=float, default=0.3)
    o = a.parse_args()
    recs = load(o.data, o.features)
    label(recs, o.k)
    X, y = training_windows(recs, o.stride, o.horizon)
    lo, hi = X.min(0), X.max(0)
    span = np.where(hi > lo, hi - lo, 1.0)
    print('training windows per class (none, task, control, collision):', np.bincount(y, minlength=4))
    for cell in o.cells.split(','):
        lc, lg = (float(v) for v in cell.split(':'))
        clf = SVC(C=2.0**lc, gamma=2.0**lg, class_weight='balanced').fit((X - lo) / span, y)
        print('log2 C %g, log2 gamma %g: %s' % (lc, lg, score(recs, clf, lo, span, o.window)), flush=True)


if __name__ == '__main__':
    main()
