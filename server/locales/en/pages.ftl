# The participant's pages: the frame of every page, the introduction, the
# consent form's frame, the raffle, the thanks and the withdrawal.
# Every message here is shipped in every language (a test holds them together).

## Every page

site-name = Sophie's Kitchen
footer-withdraw = Withdraw from the study
footer-privacy = Each person plays once. Nothing identifying you (no IP address, no browser details) is stored.
language-choice = Language

## The introduction (/)

study-description = Teach Sophie, a small robot, to bake a cake in a virtual kitchen. She learns from your feedback by trial and error.
intro-how-heading = How it works
intro-step-consent = You read and accept the consent form.
intro-step-teach = You read short instructions and teach Sophie in the kitchen, as long as you like.
intro-step-test = When you think she is ready, Sophie tries to bake the cake on her own.
intro-step-survey = { $items ->
    [one] You answer one short question about the experience.
   *[other] You answer { $items } short questions about the experience.
}
intro-step-raffle = If you like, you enter the raffle with an email address.
intro-play-once = Please play only once.
intro-play-once-why = We learn most from first encounters with Sophie.
intro-raffle = Everyone who completes the study may enter a raffle ({ $tickets } tickets per entry). The email address is kept apart from your answers and cannot be linked to them.
intro-progress = { $completed } of { $target } participants have completed the study so far.
intro-continue = Continue where you left off
intro-mturk-preview-heading = Accept the HIT to begin.
intro-mturk-preview = This is a preview: once you accept the HIT on Mechanical Turk, this page lets you start.
intro-begin = Begin
intro-unsupported = Sorry, this browser cannot run the game (it needs WebAssembly and a canvas). Please try a current version of Firefox, Chrome, Edge or Safari.
intro-unsupported-back = Go back to { $platform }
intro-noscript = The game needs JavaScript. Please enable it for this page.

## The consent form (/consent); its sections are in consent.ftl

consent-heading = Consent to take part
consent-lead = Please read this page. It explains the study in plain words.
consent-contact = Contact: { $contact }
study-contact = the study team, at the address given where you found this study
consent-agree = I agree
consent-decline = No thanks

## The raffle (/raffle)

raffle-heading = The raffle
raffle-lead = Thank you for completing the study. If you like, enter the raffle: each entry has { $tickets } tickets. Your email address is stored on its own, with a random number and the date only, never with your session or answers, and is used only to contact the winners.
raffle-email = Email address:
raffle-enter = Enter the raffle
raffle-skip = No thanks, I am done

## The end (/thanks) and a platform's return

thanks-heading = Thank you!
thanks-finished = Your session is complete and all of it has arrived safely. Thank you for teaching Sophie.
thanks-in-raffle = You are in the raffle. Good luck!
thanks-once = Please do not take part a second time.
thanks-interest = Thank you for your interest in the study.
mturk-submitting = Your HIT is being submitted to Mechanical Turk. If nothing happens within a few seconds, press the button.
mturk-submit = Submit the HIT

## Withdrawing (/withdraw)

withdraw-heading = Withdraw from the study
withdraw-what = Withdrawing deletes everything this study stored about your session: the game log, your answers and your assignment. This cannot be undone.
withdraw-raffle = A raffle entry, if you made one, is stored apart from your session and cannot be found from it; it stays in the draw unless you ask the study team to remove your address.
withdraw-delete = Delete my data
withdraw-keep = Keep my data
withdraw-nothing = This browser has no session of the study, so there is nothing to delete here.

## Page titles and the forms' refusals

title-welcome = Welcome
title-consent = Consent
title-play = Teach Sophie
title-questionnaire = Questionnaire
title-raffle = Raffle
title-thanks = Thank you
title-withdraw = Withdraw
consent-choose = Please choose "I agree" or "No thanks".
raffle-invalid-email = Please enter an email address such as name@example.org.
raffle-email-entered = This address has already entered the raffle.
session-complete = Your session is complete.
declined-short = Thank you for considering the study. Nothing about you was stored.
