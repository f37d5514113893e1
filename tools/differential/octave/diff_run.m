function diff_run (out, episodes, stop, noise, transfer, q_init, nash, seed, save_eps)
  % Learn with the original's Dribbling2d (in the current directory) for ``stop`` of its
  % ``episodes`` episodes (the exploration schedule is that of ``episodes``), every draw recorded;
  % save the draws, the step snapshots, each episode's statistics and the Q tables after the
  % episodes in ``save_eps`` into ``out`` (MAT-file v7).
  global DIFF
  DIFF = struct ("ep", 0, "stop", stop, "save_eps", save_eps, "in_randi", false, "randi_u", [], ...
                 "rec", zeros (65536, 8), "nrec", 0, "snap", zeros (16384, 26), "nsnap", 0, ...
                 "world_pending", false, "stats", zeros (stop, 11));
  DIFF.Q = {};
  % Octave's own randi under another name, so that the randi stand-in can call it
  core = fullfile (OCTAVE_HOME (), "share", "octave", OCTAVE_VERSION (), "m", "general", "randi.m");
  tmp = tempname ();
  mkdir (tmp);
  txt = regexprep (fileread (core), "function ri = randi \\(", "function ri = diff_core_randi (", "once");
  fid = fopen (fullfile (tmp, "diff_core_randi.m"), "w");
  fputs (fid, txt);
  fclose (fid);
  addpath (tmp);
  builtin ("rand", "twister", seed);
  builtin ("randn", "twister", seed);
  % conf as RUN_SCRIPT.m builds it, with the method's values
  conf.episodes = episodes;
  conf.EXPL_EPISODES_FACTOR = 8;
  conf.Runs = 1;
  conf.NOISE = noise;
  conf.TRANSFER = transfer;
  conf.Q_INIT = q_init;
  conf.nash = nash;
  conf.maxDistance = 6000;
  conf.th_max = [250 15 15];
  conf.DRAWS = 1;
  conf.Voffset = 1;
  conf.V_action_steps = [25, 20, 20]/4;
  conf.Vr_max = [100 40 40];
  conf.Vr_min = -conf.Vr_max;
  conf.Vr_min(1) = conf.Voffset;
  conf.feature_step = [50, 10, 10];
  conf.feature_min = [0, -30, -30];
  conf.feature_max = [600, 30, 30];
  conf.maxDeltaV = conf.Vr_max.*[1/3 1/3 1/2];
  conf.Ts = 0.2;
  try
    Dribbling2d (1, conf);
  catch err
    if (! strcmp (err.identifier, "differential:stop"))
      rethrow (err);
    end
  end
  rec = DIFF.rec(1:DIFF.nrec, :);
  snap = DIFF.snap(1:DIFF.nsnap, :);
  stats = DIFF.stats(1:DIFF.ep, :);
  nq = numel (DIFF.Q);
  q_eps = zeros (1, nq);
  Q = zeros (3, 637, 17, nq);
  for j = 1:nq
    q_eps(j) = DIFF.Q{j}{1};
    for a = 1:3
      Q(a, :, :, j) = DIFF.Q{j}{a+1};
    end
  end
  save ("-v7", out, "rec", "snap", "stats", "q_eps", "Q");
end
