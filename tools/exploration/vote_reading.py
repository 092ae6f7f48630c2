#!/usr/bin/python3
"""Scores held-out task/control events of `cep-trainer evaluate --dump` by a majority vote (see README.md)."""
import argparse, collections, csv, os


def main():
    a = argparse.ArgumentParser(description=__doc__)
    a.add_argument('--dump', required=True, help='directory written by evaluate --dump')
    a.add_argument('--data', required=True, help='the recordings (for contact_force)')
    a.add_argument('--window', type=float, default=0.3, help='vote up to onset + this [s]')
    o = a.parse_args()
    res = {'task_contact': [0, 0], 'control_contact': [0, 0]}
    for f in sorted(os.listdir(o.dump)):
        rows = list(csv.DictReader(open(os.path.join(o.dump, f))))
        rec = csv.DictReader(l for l in open(os.path.join(o.data, f)) if not l.startswith('#'))
        force = [float(x.get('contact_force') or 0) for x in rec]
        events = collections.defaultdict(list)
        for i, r in enumerate(rows):
            if int(r['event']):
                events[int(r['event'])].append(i)
        for idx in events.values():
            labels = [rows[i]['label'] for i in idx if rows[i]['label'] not in ('', 'none')]
            if not labels or labels[0] not in res:
                continue
            onset = next((i for i in idx if force[i] > 1.0), idx[0])
            t0 = float(rows[onset]['t'])
            votes = [rows[i]['frame_verdict'] for i in idx
                     if float(rows[i]['t']) <= t0 + o.window and rows[i]['frame_verdict'] != 'none']
            res[labels[0]][1] += 1
            res[labels[0]][0] += bool(votes) and collections.Counter(votes).most_common(1)[0][0] == labels[0]
    bal = (res['task_contact'][0] / res['task_contact'][1] + res['control_contact'][0] / res['control_contact'][1]) / 2
    print('task %d/%d, control %d/%d, balanced %.1f %%' % (*res['task_contact'], *res['control_contact'], 100 * bal))


if __name__ == '__main__':
    main()
