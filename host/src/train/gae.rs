//! Generalised advantage estimation (Schulman et al. 2016) over a rollout of
//! `steps x envs`, with terminal states cut and truncated ones bootstrapped
//! (the trainer folds `gamma * V(final obs)` into the reward of a truncated step).

/// Advantages and returns (`advantage + value`) for a rollout stored
/// step-major (`t * envs + e`). `dones[t * envs + e]` ends the episode after
/// step `t` (no bootstrap across it); `last_values` are `V(s_T)` for each env.
pub fn gae(
    rewards: &[f32],
    values: &[f32],
    dones: &[bool],
    last_values: &[f32],
    envs: usize,
    gamma: f32,
    lambda: f32,
) -> (Vec<f32>, Vec<f32>) {
    let n = rewards.len();
    let steps = n.checked_div(envs).unwrap_or(0);
    let mut adv = vec![0.0f32; n];
    for (e, &last) in last_values.iter().enumerate().take(envs) {
        let mut next_value = last;
        let mut running = 0.0f32;
        for t in (0..steps).rev() {
            let i = t * envs + e;
            let live = if dones[i] { 0.0 } else { 1.0 };
            let delta = rewards[i] + gamma * next_value * live - values[i];
            running = delta + gamma * lambda * live * running;
            adv[i] = running;
            next_value = values[i];
        }
    }
    let returns = adv.iter().zip(values).map(|(a, v)| a + v).collect();
    (adv, returns)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_worked_example_by_hand() {
        // one env, three steps, gamma 0.5, lambda 0.5, episode ends after step 1
        // values 1, 2, 3; rewards 1, 1, 1; V(s_3) = 4
        // step 2: delta = 1 + 0.5 * 4 - 3 = 0;            A2 = 0
        // step 1: done: delta = 1 - 2 = -1;                A1 = -1
        // step 0: delta = 1 + 0.5 * 2 - 1 = 1;             A0 = 1 + 0.25 * (-1) = 0.75
        let (a, r) = gae(
            &[1.0, 1.0, 1.0],
            &[1.0, 2.0, 3.0],
            &[false, true, false],
            &[4.0],
            1,
            0.5,
            0.5,
        );
        assert_eq!(a, vec![0.75, -1.0, 0.0]);
        assert_eq!(r, vec![1.75, 1.0, 3.0]);
    }

    #[test]
    fn lambda_one_gives_discounted_returns_and_envs_are_independent() {
        // two envs interleaved; env 0 never ends, env 1 ends after its last step
        let rewards = [1.0, 10.0, 1.0, 10.0, 1.0, 10.0];
        let values = [0.0; 6];
        let dones = [false, false, false, false, false, true];
        let (_, r) = gae(&rewards, &values, &dones, &[8.0, 100.0], 2, 0.5, 1.0);
        // env 0: 1 + 0.5 (1 + 0.5 (1 + 0.5 * 8)) = 2.75; then 3.5, 5
        assert_eq!([r[0], r[2], r[4]], [2.75, 3.5, 5.0]);
        // env 1: 10 + 5 + 2.5, 10 + 5, 10 (no bootstrap after its end)
        assert_eq!([r[1], r[3], r[5]], [17.5, 15.0, 10.0]);
    }
}
