// Spot's vocabulary as the API names it: the legs and the kinds of joint signal, each with
// its unit (prepare.robot.LEGS and KINDS; tests/test_frontend.py keeps them equal).

export const LEGS = ["fl", "fr", "hl", "hr"];
export const KINDS = [["position", "rad"], ["velocity", "rad/s"], ["effort", "N m"]];
