"""Compiled ORCA kernel: RVO2's agent step, for every scene of a batch in parallel.

The math is RVO2's (van den Berg et al., Agent.cc): one ORCA half-plane per neighbour, then the 2-D
linear programs linearProgram1/2/3 with RVO2's order-dependent fallback for infeasible programs. It
is written once, as scalar code compiled by numba, because a crowd step is thousands of tiny linear
programs: as numpy array code it is bound by per-call overhead and memory traffic and ends up slower
than RVO2 itself (measured: bench/bench_labels.py, docs/benchmarks.md). Scenes run in parallel
(``prange``); within a scene every agent sees the state at the start of the step, as in RVO2's doStep.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

EPS = 1e-5  # RVO_EPSILON


@njit(cache=True, inline="always")
def _det(ax, ay, bx, by):
    return ax * by - ay * bx


@njit(cache=True)
def _lp1(P, D, line, radius, opt_x, opt_y, direction_opt):
    """Optimum on line ``line`` subject to lines 0..line-1 and the speed circle. Returns (ok, x, y)."""
    px, py, dx, dy = P[line, 0], P[line, 1], D[line, 0], D[line, 1]
    dot = px * dx + py * dy
    disc = dot * dot + radius * radius - (px * px + py * py)
    if disc < 0.0:
        return False, 0.0, 0.0
    s = math.sqrt(disc)
    t_left, t_right = -dot - s, -dot + s
    for j in range(line):
        denom = _det(dx, dy, D[j, 0], D[j, 1])
        numer = _det(D[j, 0], D[j, 1], px - P[j, 0], py - P[j, 1])
        if abs(denom) <= EPS:
            if numer < 0.0:
                return False, 0.0, 0.0
            continue
        t = numer / denom
        if denom >= 0.0:
            t_right = min(t_right, t)
        else:
            t_left = max(t_left, t)
        if t_left > t_right:
            return False, 0.0, 0.0
    if direction_opt:
        t = t_right if opt_x * dx + opt_y * dy > 0.0 else t_left
    else:
        t = dx * (opt_x - px) + dy * (opt_y - py)
        t = min(max(t, t_left), t_right)
    return True, px + t * dx, py + t * dy


@njit(cache=True)
def _lp2(P, D, n, radius, opt_x, opt_y, direction_opt):
    """Closest point to opt (or farthest along it) in the half-planes and circle. Returns (fail, x, y)."""
    if direction_opt:
        rx, ry = opt_x * radius, opt_y * radius
    elif opt_x * opt_x + opt_y * opt_y > radius * radius:
        norm = math.sqrt(opt_x * opt_x + opt_y * opt_y)
        rx, ry = opt_x / norm * radius, opt_y / norm * radius
    else:
        rx, ry = opt_x, opt_y
    for i in range(n):
        if _det(D[i, 0], D[i, 1], P[i, 0] - rx, P[i, 1] - ry) > 0.0:
            ok, x, y = _lp1(P, D, i, radius, opt_x, opt_y, direction_opt)
            if not ok:
                return i, rx, ry
            rx, ry = x, y
    return n, rx, ry


@njit(cache=True)
def _lp3(P, D, n, begin, radius, rx, ry, proj_P, proj_D):
    """Velocity that least violates the half-planes from ``begin`` on (RVO2 linearProgram3)."""
    distance = 0.0
    for i in range(begin, n):
        if _det(D[i, 0], D[i, 1], P[i, 0] - rx, P[i, 1] - ry) > distance:
            m = 0
            for j in range(i):
                dd = _det(D[i, 0], D[i, 1], D[j, 0], D[j, 1])
                if abs(dd) <= EPS:
                    if D[i, 0] * D[j, 0] + D[i, 1] * D[j, 1] > 0.0:
                        continue                      # parallel, same direction
                    proj_P[m, 0] = 0.5 * (P[i, 0] + P[j, 0])
                    proj_P[m, 1] = 0.5 * (P[i, 1] + P[j, 1])
                else:
                    t = _det(D[j, 0], D[j, 1], P[i, 0] - P[j, 0], P[i, 1] - P[j, 1]) / dd
                    proj_P[m, 0] = P[i, 0] + t * D[i, 0]
                    proj_P[m, 1] = P[i, 1] + t * D[i, 1]
                ex, ey = D[j, 0] - D[i, 0], D[j, 1] - D[i, 1]
                norm = math.sqrt(ex * ex + ey * ey)
                proj_D[m, 0], proj_D[m, 1] = ex / norm, ey / norm
                m += 1
            fail, x, y = _lp2(proj_P, proj_D, m, radius, -D[i, 1], D[i, 0], True)
            if fail == m:
                rx, ry = x, y
            distance = _det(D[i, 0], D[i, 1], P[i, 0] - rx, P[i, 1] - ry)
    return rx, ry


@njit(cache=True)
def _orca_line(px, py, rvx, rvy, vx, vy, r, time_horizon, dt):
    """Half-plane of permitted velocities against one neighbour: (point_x, point_y, dir_x, dir_y)."""
    dist_sq = px * px + py * py
    r_sq = r * r
    if dist_sq > r_sq:
        inv_t = 1.0 / time_horizon
        wx, wy = rvx - inv_t * px, rvy - inv_t * py
        w_len_sq = wx * wx + wy * wy
        w_dot_p = wx * px + wy * py
        if w_dot_p < 0.0 and w_dot_p * w_dot_p > r_sq * w_len_sq:
            w_len = math.sqrt(w_len_sq)
            ux, uy = wx / w_len, wy / w_len
            dx, dy = uy, -ux
            s = r * inv_t - w_len
            u_x, u_y = s * ux, s * uy
        else:
            leg = math.sqrt(dist_sq - r_sq)
            if _det(px, py, wx, wy) > 0.0:
                dx, dy = (px * leg - py * r) / dist_sq, (px * r + py * leg) / dist_sq
            else:
                dx, dy = -(px * leg + py * r) / dist_sq, -(-px * r + py * leg) / dist_sq
            along = rvx * dx + rvy * dy
            u_x, u_y = along * dx - rvx, along * dy - rvy
    else:
        # Already overlapping: resolve within one step (cut-off circle of time dt).
        inv_t = 1.0 / dt
        wx, wy = rvx - inv_t * px, rvy - inv_t * py
        w_len = math.sqrt(wx * wx + wy * wy)
        ux, uy = (wx / w_len, wy / w_len) if w_len > 0.0 else (1.0, 0.0)
        dx, dy = uy, -ux
        s = r * inv_t - w_len
        u_x, u_y = s * ux, s * uy
    return vx + 0.5 * u_x, vy + 0.5 * u_y, dx, dy


@njit(cache=True)
def _scene_neighbours(b, pos, vel, present, last_seen, step, neighbor_dist, max_neighbors,
                      cos_half_fov, near_radius, window, visibility, nb_idx, nb_count, nb_d2):
    """Fill nb_idx[i, :nb_count[i]] with i's neighbours, nearest first (RVO2's insertion rule)."""
    N = present.shape[1]
    range_sq0 = neighbor_dist * neighbor_dist
    near_sq = near_radius * near_radius
    for i in range(N):
        nb_count[i] = 0
        if not present[b, i]:
            continue
        vx, vy = vel[b, i, 0], vel[b, i, 1]
        speed = math.sqrt(vx * vx + vy * vy)
        range_sq = range_sq0
        for j in range(N):
            if j == i or not present[b, j]:
                continue
            rx, ry = pos[b, j, 0] - pos[b, i, 0], pos[b, j, 1] - pos[b, i, 1]
            d2 = rx * rx + ry * ry
            if visibility:
                if d2 < range_sq0:
                    # At rest an agent has no heading and sees all around.
                    if speed == 0.0 or d2 < near_sq or (rx * vx + ry * vy) >= cos_half_fov * math.sqrt(d2) * speed:
                        last_seen[b, i, j] = step
                if step - last_seen[b, i, j] >= window:
                    continue
            if d2 < range_sq:
                k = nb_count[i]
                if k < max_neighbors:
                    nb_count[i] = k + 1
                else:
                    k = max_neighbors - 1
                while k > 0 and d2 < nb_d2[i, k - 1]:
                    nb_idx[i, k] = nb_idx[i, k - 1]
                    nb_d2[i, k] = nb_d2[i, k - 1]
                    k -= 1
                nb_idx[i, k] = j
                nb_d2[i, k] = d2
                if nb_count[i] == max_neighbors:
                    range_sq = nb_d2[i, max_neighbors - 1]


# nogil: the simulator node computes ground truth in a worker thread while its timer keeps ticking.
@njit(cache=True, parallel=True, nogil=True)
def rollout_kernel(pos, vel, goal, present, leader, last_seen, step0, n_frames, steps_per_frame,
                   dt, neighbor_dist, max_neighbors, time_horizon, radius, max_speed, slowdown_dist,
                   cos_half_fov, near_radius, window, visibility, traj_out, nbr_out, record):
    """Advance every scene n_frames frames in place; write positions and neighbour sets per frame.

    nbr_out[b, i, f, j] is set when j is in i's neighbour set computed from the state at frame f+1
    (the set used for the following step); the last frame's set is computed after the final step.
    """
    B, N = present.shape
    K = max_neighbors
    for b in prange(B):
        nb_idx = np.zeros((N, K), np.int64)
        nb_count = np.zeros(N, np.int64)
        nb_d2 = np.zeros((N, K))
        new_vel = np.zeros((N, 2))
        P = np.zeros((K, 2))
        D = np.zeros((K, 2))
        proj_P = np.zeros((K, 2))
        proj_D = np.zeros((K, 2))
        step = step0
        total = n_frames * steps_per_frame
        for s in range(total + (1 if record else 0)):
            for i in range(N):
                lead = leader[b, i]
                if present[b, i] and lead >= 0:
                    goal[b, i, 0], goal[b, i, 1] = pos[b, lead, 0], pos[b, lead, 1]
            _scene_neighbours(b, pos, vel, present, last_seen, step, neighbor_dist, K, cos_half_fov,
                              near_radius, window, visibility, nb_idx, nb_count, nb_d2)
            if record and s > 0 and s % steps_per_frame == 0:
                f = s // steps_per_frame - 1
                for i in range(N):
                    for k in range(nb_count[i]):
                        nbr_out[b, i, f, nb_idx[i, k]] = True
            if s == total:
                break
            for i in range(N):
                if not present[b, i]:
                    continue
                gx, gy = goal[b, i, 0] - pos[b, i, 0], goal[b, i, 1] - pos[b, i, 1]
                dist = math.sqrt(gx * gx + gy * gy)
                if dist > slowdown_dist:
                    gx, gy = gx / dist * max_speed, gy / dist * max_speed
                speed_limit = 0.0 if dist < radius else max_speed
                vx, vy = vel[b, i, 0], vel[b, i, 1]
                n = nb_count[i]
                for k in range(n):
                    j = nb_idx[i, k]
                    P[k, 0], P[k, 1], D[k, 0], D[k, 1] = _orca_line(
                        pos[b, j, 0] - pos[b, i, 0], pos[b, j, 1] - pos[b, i, 1],
                        vx - vel[b, j, 0], vy - vel[b, j, 1], vx, vy, 2.0 * radius, time_horizon, dt)
                fail, x, y = _lp2(P, D, n, speed_limit, gx, gy, False)
                if fail < n:
                    x, y = _lp3(P, D, n, fail, speed_limit, x, y, proj_P, proj_D)
                new_vel[i, 0], new_vel[i, 1] = x, y
            for i in range(N):
                if present[b, i]:
                    vel[b, i, 0], vel[b, i, 1] = new_vel[i, 0], new_vel[i, 1]
                    pos[b, i, 0] += new_vel[i, 0] * dt
                    pos[b, i, 1] += new_vel[i, 1] * dt
            step += 1
            if (s + 1) % steps_per_frame == 0:
                f = (s + 1) // steps_per_frame - 1
                for i in range(N):
                    if present[b, i]:
                        traj_out[b, i, f, 0], traj_out[b, i, f, 1] = pos[b, i, 0], pos[b, i, 1]
